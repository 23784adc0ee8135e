# pre-commit (https://pre-commit.com): `.venv/bin/pre-commit install` once per clone.
# Local hooks only: they run the project's own pinned tools from .venv, nothing is downloaded.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy --strict (library)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        files: ^src/
      - id: import-contracts
        name: import contracts (lint-imports)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        files: ^src/
      - id: dvc-deps
        name: dvc.yaml library deps match the code
        entry: .venv/bin/python scripts/sync_pipeline.py --check
        language: system
        pass_filenames: false
        files: ^(src/|notebooks/|dvc\.yaml)
