name: ablations
description: >
  Beyond the paper, on the 2D plate at 1/16 of the training data (data, seeds, steps and
  pre-trained checkpoints of experiments/table2.yaml, which this table includes): L2-SP towards
  the pre-trained weights with lambda = 1e-3 and 1e-2 for SguNet fine-tuned with the Uniform
  mapping (the lambda = 0 counterpart is Table 2's "sgunet, Fine-tuned (uni)" row); DFS-pooling
  U-Net vs no U-Net at equal parameters: each SguNet row against the MGN row (the same encoder and
  decoder around a flat 6-block Processor: 566,724 parameters, SguNet's count), scratch and FT-Uniform.
command: sgunet experiment experiments/table2.yaml && sgunet experiment experiments/ablations.yaml
data: data/plate2d
generate: {scenario: deformable_plate, splits: {train: 675, valid: 135, test: 135}, seed: 0}
out: results/ablations
runs_dir: runs/ablations
steps: 4000
overrides: [train.valid_every=500, train.valid_trajectories=20, train.checkpoint_every=250, train.log_every=50, train.valid_batch=8]
evaluate: [test]
evaluate_batch: 8  # trajectories rolled out together when scoring (the same numbers, faster)
models: {sgunet: sgunet_deformable_plate}
pretrained: {sgunet: abcd-mini}  # shipped from experiments/pretrain.yaml
include: [{out: results/table2, fractions: [16]}]
grid:
  - {models: [sgunet], methods: [uniform], fractions: [16], seeds: [1, 2, 3, 4, 5], l2sp: 0.001, tag: l2sp1e3}
  - {models: [sgunet], methods: [uniform], fractions: [16], seeds: [1, 2, 3, 4, 5], l2sp: 0.01, tag: l2sp1e2}
