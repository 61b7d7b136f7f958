#!/usr/bin/env bash
# Can the 3D recipe fit the one-step map at all? The shipped model's one-step error from the true state
# is nearly as large on plates it trained on as on validation plates (it underfits, it does not
# overfit), and two independently trained models share most of it. So: the same recipe trained on a
# single training plate (--fraction 120), with the recipe's input noise and without any, for 600
# steps each (about 12 passes over the plate's 100 steps), then the one-step error on that plate
# (experiments/one_step_error.py --split trained) beside the shipped model's on its training and
# validation plates. Writes results/plate3d_recipes/diagnostics/one_step_fit_*.json, which
# experiments/plate3d_report.py turns into a line of docs/accuracy.md.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
out=results/plate3d_recipes/diagnostics
recipe="sgunet_deforming_plate --data data/plate3d_v2 --steps 600 --fraction 120 --seed 1 train.batch_size=2
  train.valid_every=100000 train.valid_trajectories=1 train.checkpoint_every=250 train.log_every=50 train.lr=1.0e-3
  train.lr_final=1.0e-5 train.lr_warmup=100 train.lr_schedule=cosine model.node_displacement=false model.edge_lookahead=true"
one_step() {  # name, run, split, checkpoint: the JSON lands whole or not at all
  tmp=$(mktemp)
  python experiments/one_step_error.py "$2" --data data/plate3d_v2 --split "$3" --checkpoint "$4" > "$tmp"
  mv "$tmp" "$out/one_step_fit_$1.json"
}
for noise in 0.0015 0; do
  name=noise; [ $noise = 0 ] && name=clean
  [ -f runs/single_plate_$name/summary.json ] || sgunet train $recipe --out runs/single_plate_$name data.noise_std=$noise --resume
  one_step $name runs/single_plate_$name trained last
done
# the shipped model's last training run (runs/plate3d_longest of experiments/run_all.sh)
one_step plate3d_trained runs/plate3d_longest trained best
one_step plate3d_valid runs/plate3d_longest valid best
