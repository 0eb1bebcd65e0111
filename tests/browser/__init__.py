"""The real-browser suite (see conftest.py)."""
