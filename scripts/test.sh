#!/usr/bin/env bash
# The test suite: formatter and linter (ruff), type checker (mypy), then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff format --check dough_framework plugins tests bench examples servers scripts
.venv/bin/ruff check dough_framework plugins tests bench examples servers scripts
.venv/bin/mypy dough_framework plugins servers
.venv/bin/python -m pytest -n 2 -q "$@"
