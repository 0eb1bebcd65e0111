"""The instructor's side of each lab: references, mistakes' answers, hidden cases."""

from __future__ import annotations

from . import evolution, field, table2, tracking, vision

#: Every lab whose cases have stored or worked-out values.
LABS = (vision.LAB, field.LAB, evolution.LAB, tracking.LAB, table2.LAB)
