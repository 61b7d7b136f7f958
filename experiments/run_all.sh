#!/usr/bin/env bash
# Every experiment in priority order; each step resumes where an earlier call stopped (time budgets
# and checkpoints), two runs at a time with one thread each. experiments/pretrain.yaml keeps the configs'
# input noise: the screen of experiments/pretrain_noise.yaml ended level (results/pretrain_noise/table.md).
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1

# a shipped plate model: train it (unless finished; --resume goes on from last.pt if a run was stopped),
# generate its fresh test plates (sgunet generate completes an interrupted set and skips a finished one),
# score it on them and write its card
ship_plate() {  # name, run folder, training command, fresh-data command, fresh-data folder, data command, what it is
  [ -f "$2/summary.json" ] || eval "$3 --resume"
  eval "$4"
  python experiments/ship_pretrained.py "$1" "$2" --data-command "$6" --train-command "$3" \
    --fresh "$5" --fresh-command "$4" --what "$7"
}

sgunet experiment experiments/pretrain_noise.yaml --jobs 2
sgunet experiment experiments/pretrain.yaml --jobs 2
# each command is written once: run with eval, and shown as is on the model cards (copy-pasteable)
data_abcd="sgunet generate abcd --out data/abcd_v2 --num 1100 --seed 2 --options '{\"pool_size\": 200}'"  # = pretrain.yaml's generate
fresh_abcd="sgunet generate abcd --out data/abcd_fresh --num 40 --split test --seed 7 --options '{\"pool_size\": 300}'"
eval "$fresh_abcd"  # completes an interrupted set, skips a finished one
for model in sgunet mgn; do
  name=abcd-mini; [ $model = mgn ] && name=abcd-mini-mgn
  python experiments/ship_pretrained.py $name runs/pretrain/${model}_scratch_f1_s0 \
    --data-command "$data_abcd" --train-command "sgunet experiment experiments/pretrain.yaml" \
    --fresh data/abcd_fresh --fresh-command "$fresh_abcd" \
    --what "Pre-trained on ABCD-mini, to fine-tune on a new part or load case" --pool 200
  # each fresh pair's scores, for the pair-by-pair comparison of the two pre-trained models (experiments/summary.py)
  sgunet evaluate $name --data data/abcd_fresh --batch 8 --out results/pretrain/fresh/$name.json
done
sgunet experiment experiments/table2.yaml --jobs 2 --only _f16_
sgunet experiment experiments/ablations.yaml --jobs 2
# the shipped 2D model: the config the 2D study prefers on validation (docs/accuracy.md), all 675 training plates of Table 2's data, 130 min of one core
train_2d="sgunet train sgunet_deformable_plate_pool8 --data data/plate2d --out runs/plate2d --minutes 130 --steps 60000 --seed 1 train.valid_every=1000 train.valid_trajectories=20 train.checkpoint_every=500"
fresh_2d="sgunet generate deformable_plate --out data/plate2d_fresh --num 40 --split test --seed 101"
ship_plate plate2d runs/plate2d "$train_2d" "$fresh_2d" data/plate2d_fresh \
  "sgunet experiment experiments/table2.yaml (its generate section: data/plate2d)" "A 2D plate simulator"
sgunet experiment experiments/plate3d_recipes.yaml --jobs 2
# the shipped 3D model: from scratch with the recipe the 3D study prefers on validation (noise15e4_lookahead), all 120 training plates, 2 h of one core
train_3d="sgunet train sgunet_deforming_plate --data data/plate3d_v2 --out runs/plate3d --minutes 120 --steps 100000 --seed 1 train.batch_size=2 train.valid_every=500 train.valid_trajectories=10 train.checkpoint_every=250 train.log_every=50 train.valid_batch=4 train.lr=1.0e-3 train.lr_final=1.0e-5 train.lr_warmup=100 train.lr_schedule=cosine model.node_displacement=false data.noise_std=0.0015 model.edge_lookahead=true"
fresh_3d="sgunet generate deforming_plate --out data/plate3d_fresh --num 20 --split test --seed 41 --steps 100 --options '{\"target_vertices\": 500}'"
data_3d="sgunet experiment experiments/plate3d_recipes.yaml (its generate section: data/plate3d_v2)"
what_3d="A 3D plate simulator: a plate clamped at one end, bent by an actuator"
[ -f runs/plate3d/summary.json ] || eval "$train_3d --resume"
eval "$fresh_3d"
# then continued from that model's best checkpoint at a lower LR for 115 min more; validation prefers
# it (docs/accuracy.md), so it is the one shipped, its card counting both trainings
train_3d_long="sgunet train sgunet_deforming_plate --data data/plate3d_v2 --out runs/plate3d_long --init runs/plate3d/best.pt --minutes 115 --steps 100000 --seed 2 train.batch_size=2 train.valid_every=500 train.valid_trajectories=10 train.checkpoint_every=250 train.log_every=50 train.valid_batch=4 train.lr=3.0e-4 train.lr_final=1.0e-6 train.lr_warmup=100 train.lr_schedule=cosine model.node_displacement=false data.noise_std=0.0015 model.edge_lookahead=true"
[ -f runs/plate3d_long/summary.json ] || eval "$train_3d_long --resume"
python experiments/ship_pretrained.py plate3d runs/plate3d_long --data-command "$data_3d" --train-command "$train_3d_long" \
  --fresh data/plate3d_fresh --fresh-command "$fresh_3d" --what "$what_3d" \
  --continues runs/plate3d --continues-command "$train_3d"
# then once more from the model just shipped, at a lower LR again for 105 min; validation prefers it
# (docs/accuracy.md), so it replaces that model, its card counting all three trainings
train_3d_longer="sgunet train sgunet_deforming_plate --data data/plate3d_v2 --out runs/plate3d_longer --init runs/plate3d_long/best.pt --minutes 105 --steps 100000 --seed 3 train.batch_size=2 train.valid_every=500 train.valid_trajectories=10 train.checkpoint_every=250 train.log_every=50 train.valid_batch=4 train.lr=2.0e-4 train.lr_final=1.0e-6 train.lr_warmup=100 train.lr_schedule=cosine model.node_displacement=false data.noise_std=0.0015 model.edge_lookahead=true"
[ -f runs/plate3d_longer/summary.json ] || eval "$train_3d_longer --resume"
python experiments/ship_pretrained.py plate3d runs/plate3d_longer --data-command "$data_3d" --train-command "$train_3d_longer" \
  --fresh data/plate3d_fresh --fresh-command "$fresh_3d" --what "$what_3d" --continues results/shipped/plate3d.json
# and once more from that model's weights (runs/plate3d_longer/best.pt, which the shipped plate3d.pt holds), at a
# lower LR again for 112 min; validation prefers it (docs/accuracy.md), so it replaces that model, its card counting all four trainings
train_3d_longest="sgunet train sgunet_deforming_plate --data data/plate3d_v2 --out runs/plate3d_longest --init runs/plate3d_longer/best.pt --minutes 112 --steps 100000 --seed 4 train.batch_size=2 train.valid_every=500 train.valid_trajectories=10 train.checkpoint_every=250 train.log_every=50 train.valid_batch=4 train.lr=1.5e-4 train.lr_final=1.0e-6 train.lr_warmup=100 train.lr_schedule=cosine model.node_displacement=false data.noise_std=0.0015 model.edge_lookahead=true"
[ -f runs/plate3d_longest/summary.json ] || eval "$train_3d_longest --resume"
python experiments/ship_pretrained.py plate3d runs/plate3d_longest --data-command "$data_3d" --train-command "$train_3d_longest" \
  --fresh data/plate3d_fresh --fresh-command "$fresh_3d" --what "$what_3d" --continues results/shipped/plate3d.json
sgunet experiment experiments/table3.yaml --jobs 2
sgunet experiment experiments/table2.yaml --jobs 2
python experiments/summary.py --doc docs/experiments.md
