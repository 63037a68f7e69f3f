#!/usr/bin/env bash
# Every test: set up (first run only), lint (rustfmt, clippy, ruff), the Rust tests
# (cargo test) and the Python tests (pytest). Exits non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
export PYO3_PYTHON="$PWD/.venv/bin/python"
cargo fmt --all --check
cargo clippy --release --locked --workspace --all-targets -- -D warnings
cargo test --release --locked --workspace --exclude phyllo-py
.venv/bin/ruff check python tests/python
.venv/bin/ruff format --check python tests/python
PATH="$PWD/.venv/bin:$PATH" .venv/bin/python -m pytest -q tests/python
