#!/usr/bin/env bash
# Sets everything up (venv, torch CPU, the project, Debian's Chromium) and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --with-browser
.venv/bin/ruff check .
exec .venv/bin/python -m pytest "$@"
