name: table2
description: >
  Table 2 of the paper on our generated 2D deformable plate (675 / 135 / 135 trajectories of 50
  steps, the continuity rule on, splits reshuffled per seed as appendix A says): {MGN, SguNet}
  (Table 1 rows, 566,724 parameters each) x {scratch, FT First-N, FT Uniform} x {all, 1/8, 1/16}
  data, 3 seeds (5 at 1/16), fine-tuned from the shipped ABCD-mini checkpoints (abcd-mini, abcd-mini-mgn: experiments/pretrain.yaml).
  Each run: 4,000 steps at batch 8 with the configs' recipe (warm-up and cosine LR from 1e-3 to
  1e-5), validation on 20 trajectories every 500 steps, the best-validation checkpoint scored on
  all 135 test trajectories of its seed's split. Scaled down: the paper trains 20k steps at batch 16.
command: sgunet experiment experiments/table2.yaml
data: data/plate2d
generate: {scenario: deformable_plate, splits: {train: 675, valid: 135, test: 135}, seed: 0}
out: results/table2
runs_dir: runs/table2
steps: 4000
overrides: [train.valid_every=500, train.valid_trajectories=20, train.checkpoint_every=250, train.log_every=50, train.valid_batch=8]
evaluate: [test]
evaluate_batch: 8  # trajectories rolled out together when scoring (the same numbers, faster)
models: {mgn: mgn_deformable_plate, sgunet: sgunet_deformable_plate}
pretrained: {mgn: abcd-mini-mgn, sgunet: abcd-mini}  # shipped from experiments/pretrain.yaml
pictures: {model: sgunet, seed: 1}  # per fraction: scratch, First-N and Uniform beside the ground truth
grid:
  - {models: [sgunet, mgn], methods: [scratch, first-n, uniform], fractions: [16], seeds: [1, 2, 3, 4, 5]}
  - {models: [sgunet, mgn], methods: [scratch, first-n, uniform], fractions: [1, 8], seeds: [1, 2, 3]}
