#!/usr/bin/env bash
# Sets up everything VDFP Lab needs in ./.venv (idempotent). Used by scripts/run.sh, scripts/test.sh and CI.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# torch first, as a CPU build: here `torch==2.13.0` is a local CPU wheel for Python 3.11. Elsewhere, set
# VDFP_TORCH_SPEC (for example "torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu") so that pip
# does not pull a CUDA build of several GB; the project's range then installs nothing more.
if ! .venv/bin/python -c "import torch" 2>/dev/null; then
  # shellcheck disable=SC2086
  .venv/bin/pip install -q ${VDFP_TORCH_SPEC:-torch==2.13.0}
fi
.venv/bin/pip install -q -e ".[test]"
if [ "${1:-}" = "--with-browser" ] && ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  fi
fi
