# pre-commit install   (then ruff runs on the files of every commit; `pre-commit run --all-files` on all)
# The ruff version is pinned here and should move with the `ruff` of the `test` extra.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8
    hooks:
      # the rules of pyproject.toml (E501 at its line length of 130 and RUF100 included), as in .ci/run
      - id: ruff
        args: [--fix]
      # the formatter, as `ruff format --check` in .ci/run
      - id: ruff-format
