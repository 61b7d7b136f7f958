#!/usr/bin/env bash
# Every experiment in priority order; each step resumes where an earlier call stopped (time budgets
# and checkpoints), two runs at a time with one thread each.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
sgunet experiment experiments/pretrain.yaml --jobs 2
python experiments/ship_pretrained.py abcd-mini results/pretrain/runs/sgunet_scratch_f1_s0.json
python experiments/ship_pretrained.py abcd-mini-mgn results/pretrain/runs/mgn_scratch_f1_s0.json
sgunet experiment experiments/table2.yaml --jobs 2 --only _f16_
sgunet experiment experiments/ablations.yaml --jobs 2
sgunet experiment experiments/table2.yaml --jobs 2
python experiments/summary.py --doc docs/experiments.md
