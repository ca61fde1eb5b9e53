#!/usr/bin/env bash
# Sets everything up and starts the dashboard on http://127.0.0.1:${VDFP_PORT:-8000}/
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/uvicorn app.main:app --host "${VDFP_HOST:-127.0.0.1}" --port "${VDFP_PORT:-8000}"
