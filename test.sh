#!/usr/bin/env bash
# Every test: set up (first run only), lint (rustfmt, clippy, ruff), the Rust tests
# (cargo test), the Python tests (pytest) against the wheel installed in a fresh
# virtual environment outside the source tree (so a file missing from the wheel fails
# them), and the documentation built from that install (scripts/docs.sh). Exits
# non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
export PYO3_PYTHON="$PWD/.venv/bin/python"
cargo fmt --all --check
cargo clippy --release --locked --workspace --all-targets -- -D warnings
cargo test --release --locked --workspace --exclude phyllo-py
.venv/bin/ruff check python tests/python docs scripts
.venv/bin/ruff format --check python tests/python docs scripts

# The wheel, installed with the dev requirements into a new environment from uv's
# cache (seconds once the cache is warm).
wheel=$(scripts/wheel.sh | grep '\.whl$')
installed=$(mktemp -d "${TMPDIR:-/tmp}/phyllo-installed.XXXXXX")
trap 'rm -rf "$installed"' EXIT
.venv/bin/uv venv --quiet --python .venv/bin/python "$installed/venv"
.venv/bin/uv pip install --quiet --python "$installed/venv/bin/python" \
  -r requirements-dev.txt "$wheel"
# From a directory outside the tree, so that nothing puts the checkout's python/ on
# sys.path; conftest.py checks that phyllo comes from the environment.
root=$PWD
(cd "$installed" && PHYLLO_TEST_INSTALLED=1 PATH="$installed/venv/bin:$PATH" \
  "$installed/venv/bin/python" -m pytest -q -p no:cacheprovider \
  --rootdir "$root" -c "$root/pyproject.toml" "$root/tests/python")
PHYLLO_DOCS_PYTHON="$installed/venv/bin/python" scripts/docs.sh
