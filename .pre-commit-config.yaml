# The lint tier, before a commit: `pre-commit install` (docs/testing.md, "Lint and types").
# Every hook is local and runs the venv's own tools (`python -m ...`, with the venv active), so
# nothing is downloaded; ruff and mypy run exactly the commands of tests/test_lint.py (a test
# compares them), over the whole tree, as CI does.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (tbexp, tests, tools, benchmarks)
        entry: python -m ruff check --output-format concise tbexp tests tools benchmarks
        language: system
        types_or: [python, toml]
        pass_filenames: false
      - id: mypy
        name: mypy (tbexp)
        entry: python -m mypy
        language: system
        types_or: [python, toml]
        pass_filenames: false
      - id: check-yaml
        name: YAML parses
        entry: python -c "import sys, yaml; [yaml.safe_load(open(f, encoding='utf-8')) for f in sys.argv[1:]]"
        language: system
        types: [yaml]
      - id: check-toml
        name: TOML parses
        entry: python -c "import sys, tomllib; [tomllib.load(open(f, 'rb')) for f in sys.argv[1:]]"
        language: system
        types: [toml]
      - id: no-merge-conflict-markers
        name: no merge conflict markers
        entry: '^(<<<<<<< |=======$|>>>>>>> )'
        language: pygrep
        types: [text]
  - repo: meta
    hooks:
      - id: check-hooks-apply
      - id: check-useless-excludes
