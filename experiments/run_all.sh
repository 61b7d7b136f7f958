#!/usr/bin/env bash
# Every experiment in priority order; each step resumes where an earlier call stopped (time budgets
# and checkpoints), two runs at a time with one thread each. experiments/pretrain.yaml keeps the configs'
# input noise: the screen of experiments/pretrain_noise.yaml ended level (results/pretrain_noise/table.md).
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
sgunet experiment experiments/pretrain_noise.yaml --jobs 2
sgunet experiment experiments/pretrain.yaml --jobs 2
# each command is written once: run with eval, and shown as is on the model cards (copy-pasteable)
data_abcd="sgunet generate abcd --out data/abcd_v2 --num 1100 --seed 2 --options '{\"pool_size\": 200}'"  # = pretrain.yaml's generate
fresh_abcd="sgunet generate abcd --out data/abcd_fresh --num 40 --split test --seed 7 --options '{\"pool_size\": 300}'"
[ -f data/abcd_fresh/meta.json ] || eval "$fresh_abcd"
for model in sgunet mgn; do
  name=abcd-mini; [ $model = mgn ] && name=abcd-mini-mgn
  python experiments/ship_pretrained.py $name runs/pretrain/${model}_scratch_f1_s0 \
    --data-command "$data_abcd" --train-command "sgunet experiment experiments/pretrain.yaml" \
    --fresh data/abcd_fresh --fresh-command "$fresh_abcd" \
    --what "Pre-trained on ABCD-mini, to fine-tune on a new part or load case" --pool 200
done
sgunet experiment experiments/table2.yaml --jobs 2 --only _f16_
sgunet experiment experiments/ablations.yaml --jobs 2
sgunet experiment experiments/plate3d_recipes.yaml --jobs 2
sgunet experiment experiments/table3.yaml --jobs 2
sgunet experiment experiments/table2.yaml --jobs 2
python experiments/summary.py --doc docs/experiments.md
