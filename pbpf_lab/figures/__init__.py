"""Figures of each stage (matplotlib): a face over the core, imported only when drawing.

One module per stage (``vision``, ``planning``, ``tracking``); each function takes a result
object and an optional ``ax`` and returns the matplotlib ``Figure`` it drew on. The core never
imports this package; results' ``plot()`` methods import it when called.
"""
