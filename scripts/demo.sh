#!/usr/bin/env bash
# The main job: set up, then generate a small 2D plate data set, fine-tune the shipped abcd-mini and
# train the same SguNet from scratch side by side, evaluate both beside the trivial predictors, report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
sgunet demo --out "${1:-runs/demo}"  # runs/ is ignored: a run leaves the checkout clean
