#!/usr/bin/env bash
# The release wheel of the phyllo Python package, with the `phyllo` binary in its
# scripts, into target/wheels (with --sdist the source distribution too); prints
# their paths. scripts/phyllo_backend.py says how the binary gets in.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || scripts/setup.sh
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
exec "$PY" scripts/phyllo_backend.py wheel target/wheels "$@"
