#!/usr/bin/env bash
# The main job: set up (first run only), then the soybean leaf of Baranoski & Rokne
# (1997, Table 1), both sides, 400-700 nm every 5 nm, at the paper's precision.
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
mkdir -p out
.venv/bin/phyllo spectrum --preset soybean-1997 --side both --wavelengths 400:700:5 \
  --out out/soybean-1997.csv --plot out/soybean-1997.png
echo "CSV: $PWD/out/soybean-1997.csv"
echo "PNG: $PWD/out/soybean-1997.png"
