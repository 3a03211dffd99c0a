# pre-commit install   (then ruff runs on the files of every commit; `pre-commit run --all-files` on all)
# The ruff version is pinned here and should move with the `ruff` of the `test` extra.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8
    hooks:
      # the rules of pyproject.toml, as in .ci/run
      - id: ruff
        args: [--fix]
      # configured but not in CI: the tree has never been formatted by ruff in one commit, and doing it
      # while several branches are open would conflict with each (`pre-commit run ruff-format --files F`)
      - id: ruff-format
        stages: [manual]
      # long lines (E501, at pyproject's 130) and unused noqa comments (RUF100): 284 and 70 findings in
      # the tree today, so on demand only (`pre-commit run --hook-stage manual ruff-strict --all-files`)
      - id: ruff
        name: ruff-strict
        alias: ruff-strict
        args: [--extend-select, "E501,RUF100"]
        stages: [manual]
