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

# Mitsuba's LLVM variants (phyllo.mitsuba, `phyllo render`) need a libLLVM that Dr.Jit can
# load: Debian's libllvm19 (phyllo.mitsuba points DRJIT_LIBLLVM_PATH at its libLLVM-19.so).
# Installed here where missing, as root with apt-get; otherwise the LLVM tests skip and
# `phyllo render` falls back to scalar_spectral.
LIBLLVM=/usr/lib/x86_64-linux-gnu/libLLVM-19.so
if [ ! -e "$LIBLLVM" ] && ! .venv/bin/python -c \
    "import sys, drjit as dr; sys.exit(not dr.has_backend(dr.JitBackend.LLVM))" 2>/dev/null; then
  apt_install() {
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends libllvm19 \
      >/dev/null 2>&1
  }
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 \
      && { apt_install || { apt-get update -qq >/dev/null 2>&1 && apt_install; }; }; then
    :
  else
    echo "setup: could not install libllvm19 (needs root, apt-get and a network): Mitsuba's LLVM variant is unavailable, its tests skip" >&2
  fi
fi
export PYO3_PYTHON="$PWD/.venv/bin/python"

cargo build --release --locked -p phyllo-cli
install -m 755 target/release/phyllo .venv/bin/phyllo
.venv/bin/maturin develop --release --locked --quiet -m crates/phyllo-py/Cargo.toml 2>&1 | grep -vE '^(📦|🔗|🐍|⚠️|💻|📖|✏️|🛠)' || true
.venv/bin/python -c "import phyllo" 
