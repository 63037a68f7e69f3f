#!/usr/bin/env bash
# Set-up shared by run.sh and test.sh: creates .venv/, installs the Python tools from
# PyPI, builds the Rust workspace, installs the `phyllo` binary into .venv/bin and the
# `phyllo` Python package into .venv. Idempotent: a second run only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
  else
    echo "setup: cargo (Rust) is required: https://rustup.rs" >&2
    exit 1
  fi
fi
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements-dev.txt
export PYO3_PYTHON="$PWD/.venv/bin/python"

cargo build --release --locked -p phyllo-cli
install -m 755 target/release/phyllo .venv/bin/phyllo
.venv/bin/maturin develop --release --locked --quiet -m crates/phyllo-py/Cargo.toml 2>&1 | grep -vE '^(📦|🔗|🐍|⚠️|💻|📖|✏️|🛠)' || true
.venv/bin/python -c "import phyllo" 
