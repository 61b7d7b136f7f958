name: ablations
description: >
  Beyond the paper, on the 2D plate at 1/16 of the training data (same data, seeds, steps and
  pre-trained checkpoint as experiments/table2.yaml): L2-SP on (lambda = 1e-3) for SguNet
  fine-tuned with Uniform mapping, against Table 2's 1/16 runs, which this table includes: its lambda = 0
  counterpart is the "sgunet, Fine-tuned (uni)" row; the "no U-Net at equal parameters" counterpart of each
  SguNet row is the MGN row (the same encoder and decoder around a flat 6-block Processor: 566,724
  parameters, exactly SguNet's count).
command: sgunet experiment experiments/first_round/pretrain.yaml && sgunet experiment experiments/first_round/ablations.yaml
data: data/plate2d
generate: {scenario: deformable_plate, splits: {train: 675, valid: 135, test: 135}, seed: 0}
out: results/first_round/ablations
runs_dir: runs/first_round/ablations
steps: 400
overrides: [train.batch_size=8, train.valid_every=100, train.valid_trajectories=10, train.checkpoint_every=100,
            train.log_every=50, train.lr=3.0e-4, train.lr_final=3.0e-5]
evaluate: [test]
evaluate_limit: 45
models: {sgunet: sgunet_deformable_plate}
pretrained: {sgunet: runs/first_round/pretrain/sgunet_scratch_f1_s0/best.pt}
include: [{out: results/first_round/table2, fractions: [16]}]
grid:
  - {models: [sgunet], methods: [uniform], fractions: [16], seeds: [1, 2, 3], l2sp: 0.001, tag: l2sp}
