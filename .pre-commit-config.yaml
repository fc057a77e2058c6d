# Local hooks only: hook repositories cannot be fetched on the team's machines. `pip install -e ".[dev]"`
# brings the tools; `pre-commit install` runs them before every commit; .ci/run runs the same checks.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (lint)
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff (format check)
        entry: ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy (core/hj, core/estimator, server)
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
