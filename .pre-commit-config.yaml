# pre-commit hooks (pip install pre-commit; pre-commit install): the checks of
# `python3 scripts/bootstrap.py test` that need no test run, with the tools of the repository's
# .venv (created by the bootstrap), so the versions are the ones constraints.txt pins.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/python -m ruff check
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/python -m ruff format --check
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy fdi_gym leaderboard
        # The whole package every time ([tool.mypy] in pyproject.toml): a change in one module
        # can break another's types.
        entry: .venv/bin/python -m mypy fdi_gym leaderboard
        language: system
        pass_filenames: false
        files: ^(fdi_gym/|leaderboard/|pyproject\.toml$)
      - id: mypy-baseline
        name: mypy baselines against mypy-baseline.txt
        entry: .venv/bin/python scripts/mypy_baseline.py check
        language: system
        pass_filenames: false
        files: ^(baselines/|fdi_gym/|leaderboard/|mypy-baseline\.txt$|pyproject\.toml$)
