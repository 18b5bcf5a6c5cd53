# `make venv && .venv/bin/pre-commit install` once; each commit then runs the static checks of `make lint`
# (ruff, the import-layer contracts, mypy) with the tools of the project's venv, so their versions are the
# ones the dev extras installed there.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/python -m ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/python -m ruff format --check --force-exclude
        language: system
        types: [python]
      - id: import-contracts
        name: import-layer contracts (import-linter)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy (the packages of pyproject [tool.mypy] files)
        entry: .venv/bin/python -m mypy
        language: system
        pass_filenames: false
        types: [python]
