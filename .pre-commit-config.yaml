# `pre-commit install` once (inside the project's venv); each commit then runs the same static checks as
# `make lint`, with the tools of the venv (so their versions are the ones pinned by pyproject's dev extras).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: python -m ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: python -m ruff format --check --force-exclude
        language: system
        types: [python]
      - id: import-contracts
        name: import-layer contracts (import-linter)
        entry: lint-imports
        language: system
        pass_filenames: false
        types: [python]
