# pre-commit hooks: `.venv/bin/pip install pre-commit && .venv/bin/pre-commit install`.
# Local hooks running the project's own tools from .venv (./quickstart.sh installs ruff and
# mypy with the test extras), so that the versions are those of pyproject.toml and no hook
# repository needs to be fetched.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (fmus/ and master/, [tool.mypy] in pyproject.toml)
        entry: .venv/bin/mypy
        language: system
        types: [python]
        files: ^(fmus|master)/
        # the configured files (pyproject's [tool.mypy] files), not only the staged ones
        pass_filenames: false
