name: table2
description: >
  Table 2 of the paper on our generated 2D deformable plate (675/135/135 trajectories, 50 steps,
  splits reshuffled per seed as appendix A says): {MGN, SguNet} x {scratch, FT First-N, FT Uniform}
  x {all, 1/8, 1/16} x 3 seeds, fine-tuned from the ABCD-mini checkpoints of experiments/pretrain.yaml.
  Scaled down: 400 training steps per run at batch 8 (the paper fine-tunes 20k steps at batch 16),
  validation on 10 trajectories every 100 steps, test RMSE on the first 45 of the 135 reshuffled test trajectories.
command: sgunet experiment experiments/first_round/pretrain.yaml && sgunet experiment experiments/first_round/table2.yaml
data: data/plate2d
generate: {scenario: deformable_plate, splits: {train: 675, valid: 135, test: 135}, seed: 0}
out: results/first_round/table2
runs_dir: runs/first_round/table2
steps: 400
overrides: [train.batch_size=8, train.valid_every=100, train.valid_trajectories=10, train.checkpoint_every=100,
            train.log_every=50, train.lr=3.0e-4, train.lr_final=3.0e-5]
evaluate: [test]
evaluate_limit: 45
models: {mgn: mgn_deformable_plate, sgunet: sgunet_deformable_plate}
pretrained: {mgn: runs/first_round/pretrain/mgn_scratch_f1_s0/best.pt, sgunet: runs/first_round/pretrain/sgunet_scratch_f1_s0/best.pt}
grid:
  - {models: [sgunet, mgn], methods: [scratch, first-n, uniform], fractions: [1, 8, 16], seeds: [1, 2, 3]}
