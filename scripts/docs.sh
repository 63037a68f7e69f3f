#!/usr/bin/env bash
# The documentation: the Sphinx site (docs/, with the sphinx-gallery examples run and
# their figures made) into docs/_build/html, and the Rust API docs (cargo doc) into
# target/doc, both with warnings as errors. The site is built with $PHYLLO_DOCS_PYTHON
# (default .venv/bin/python, set up by scripts/setup.sh): its phyllo package, and the
# `phyllo` command beside it, are what the pages document.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PHYLLO_DOCS_PYTHON:-.venv/bin/python}
if [ ! -x "$PY" ]; then
  scripts/setup.sh
fi
# Off-screen figures; no kernel cache shared with the tests.
export MPLBACKEND=Agg
start=$SECONDS
"$PY" -m sphinx -b html -E -W --keep-going -q docs docs/_build/html
echo "docs: docs/_build/html/index.html ($((SECONDS - start)) s)"
start=$SECONDS
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --locked --workspace --quiet
echo "docs: target/doc/phyllo_core/index.html ($((SECONDS - start)) s)"
