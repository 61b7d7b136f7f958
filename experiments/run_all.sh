#!/usr/bin/env bash
# Every experiment in priority order; each step resumes where an earlier call stopped.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
sgunet experiment experiments/pretrain.yaml --jobs 2
python experiments/ship_pretrained.py
sgunet experiment experiments/table2.yaml --jobs 2 --only _f16_
sgunet experiment experiments/ablations.yaml --jobs 2
sgunet experiment experiments/table2.yaml --jobs 2 --only _f8_
sgunet experiment experiments/table2.yaml --jobs 2
sgunet experiment experiments/table3.yaml --jobs 2
python experiments/trivial_baselines.py experiments/table2.yaml > results/table2/trivial_baselines.json
python experiments/trivial_baselines.py experiments/table3.yaml > results/table3/trivial_baselines.json
python experiments/summary.py --readme
