#!/usr/bin/env bash
# Regenerate constraints.txt, the lock every install of this repository uses (README, .ci/run,
# docker/Dockerfile), from the ranges in pyproject.toml. Run it after changing a dependency or
# to take newer releases, then run the tests:
#   bash scripts/refresh-lock.sh            # newest releases the ranges allow
#   bash scripts/refresh-lock.sh --upgrade-package numpy   # extra flags go to uv pip compile
# uv comes from PyPI into a throw-away virtual environment; nothing else is installed.
set -euo pipefail
cd "$(dirname "$0")/.."
tools=$(mktemp -d)
trap 'rm -rf "$tools"' EXIT
python3 -m venv "$tools/venv"
"$tools/venv/bin/pip" install -q 'uv>=0.9,<1'
"$tools/venv/bin/uv" pip compile pyproject.toml --all-extras --universal \
  --python-version 3.11 --annotation-style line \
  --custom-compile-command 'bash scripts/refresh-lock.sh' \
  --output-file constraints.txt "$@"
