#!/usr/bin/env bash
# Set-up shared by run.sh and test.sh: creates .venv/, installs the Python tools from
# PyPI, builds the Rust workspace, installs the `phyllo` binary into .venv/bin and the
# `phyllo` Python package into .venv, the glTF validator and the explorer's build and
# browser tools of the tests where npm is, Debian's Chromium for the explorer's browser
# tests, and Debian's libllvm19 where Mitsuba's LLVM variant cannot render without it
# (see below).
# Idempotent: a second run only rebuilds what changed.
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
.venv/bin/maturin develop --release --locked --quiet -m crates/phyllo-py/Cargo.toml 2>&1 | grep -vE '^(📦|🔗|🐍|⚠️|💻|📖|✏️|🛠|🍹|Looking in links|Ignoring |Requirement already satisfied)' || true
.venv/bin/python -c "import phyllo" 

# npm_ci DIR WHAT: the npm packages of DIR, pinned by its lock file, where npm is;
# installed again only when the lock file is newer than what npm last installed (WHAT
# says what fails without them).
npm_ci() {
  command -v npm >/dev/null 2>&1 || return 0
  local installed="$1/node_modules/.package-lock.json"
  if [ ! -e "$installed" ] || [ "$1/package-lock.json" -nt "$installed" ]; then
    npm ci --no-audit --no-fund --silent --prefix "$1" >/dev/null 2>&1 \
      || echo "setup: npm ci --prefix $1 failed: $2" >&2
  fi
}
# apt_install PACKAGE: Debian's PACKAGE, as root with apt-get (the package lists
# updated once if the first try fails); fails where that cannot be done.
apt_install() {
  [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 || return 1
  local get=(env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$1")
  "${get[@]}" >/dev/null 2>&1 || { apt-get update -qq >/dev/null 2>&1 && "${get[@]}" >/dev/null 2>&1; }
}

# The Khronos glTF validator that the tests of phyllo.gltf run (tools/gltf-validator).
npm_ci tools/gltf-validator "the glTF validator tests will fail"

# The explorer's build tools and its browser driver (tools/explorer: esbuild,
# playwright-core), and Debian's Chromium, which that driver runs headless in the
# browser tests of `phyllo serve` (where it cannot be installed, they skip).
npm_ci tools/explorer "the explorer's browser tests skip"
if [ ! -x /usr/bin/chromium ] && ! apt_install chromium; then
  echo "setup: could not install chromium (needs root, apt-get and a network): the explorer's browser tests skip" >&2
fi

# Mitsuba's LLVM variant (phyllo.mitsuba, `phyllo render`) needs a libLLVM that Dr.Jit can
# compile with: an older one (Debian 12's libLLVM-15) loads, so Dr.Jit reports an LLVM
# backend, and then aborts the process at the first render. So `python -m phyllo._llvm`
# decides by a test render in a subprocess; where it fails and Debian's libllvm19 is
# missing, it is installed here (as root, with apt-get; phyllo.mitsuba points
# DRJIT_LIBLLVM_PATH at its libLLVM-19.so). Otherwise one line says so, the LLVM tests
# skip and `phyllo render` falls back to scalar_spectral.
LIBLLVM=/usr/lib/x86_64-linux-gnu/libLLVM-19.so
# (exit status 1: it cannot render; 2: Mitsuba or its LLVM variant is missing)
probe=0
[ -e "$LIBLLVM" ] || verdict=$(.venv/bin/python -m phyllo._llvm) || probe=$?
if [ "$probe" = 1 ]; then
  if apt_install libllvm19; then
    verdict=$(.venv/bin/python -m phyllo._llvm) \
      || echo "setup: installed libllvm19, but $verdict: the LLVM tests skip" >&2
  else
    echo "setup: could not install libllvm19 (needs root, apt-get and a network) and $verdict: the LLVM tests skip, \`phyllo render\` uses scalar_spectral" >&2
  fi
fi
