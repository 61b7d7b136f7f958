#!/usr/bin/env bash
# The main job: set up, then generate a small 2D plate data set, train SguNet and MGN, evaluate, report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
sgunet demo --out "${1:-runs/demo}"  # runs/ is ignored: a run leaves the checkout clean
