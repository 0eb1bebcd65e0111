# Checks at each commit, the ones CI (.ci/run) runs:
#   pip install -e '.[lint]' pre-commit && pre-commit install
# - nbstripout: notebooks are committed without outputs (tests/test_docs.py checks it);
#   JupyterLab saves them with their outputs (2.4 MB for the walk-through).
# - ruff (the rules in pyproject.toml), ruff's format and mypy, from the venv (the versions
#   the lint extra pins, as in CI).
repos:
  - repo: https://github.com/kynan/nbstripout
    rev: 0.8.1
    hooks:
      - id: nbstripout
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types: [python]
        files: ^pbpf_lab/
        pass_filenames: false
