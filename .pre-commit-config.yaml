# Notebooks are committed without outputs (tests/test_docs.py checks it): JupyterLab saves
# them with their outputs (2.4 MB for the walk-through), so strip them before each commit.
#   pip install pre-commit && pre-commit install
repos:
  - repo: https://github.com/kynan/nbstripout
    rev: 0.8.1
    hooks:
      - id: nbstripout
