"""The potential field in 3D with meshcat: a face over the core (paper eq. 4-5, §3.3).

The core never imports this package (nor meshcat); neither do the 2D widgets.
"""
