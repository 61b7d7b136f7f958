name: pretrain_noise
description: >
  The input noise of pre-training, chosen on ABCD-mini validation before the 4-core-hour runs:
  SguNet (sgunet_abcd) with the pre-training recipe of experiments/pretrain.yaml for 25 minutes of
  one core each, the configs' noise 0.0005 (a fifth of the 0.0017-0.0032 RMS per-step motion of
  the free nodes of these pairs) against 0.002 (about one step: the 2D study found noise near one
  step far better than a third of it). One seed per row, both rows side by side (one per core);
  scored on all 55 validation pairs next to the trivial predictors. Scaled down: a screen, not a
  study.
command: sgunet experiment experiments/pretrain_noise.yaml
data: data/abcd_v2
generate: {scenario: abcd, splits: {train: 990, valid: 55, test: 55}, seed: 2, options: {pool_size: 200}}
out: results/pretrain_noise
runs_dir: runs/pretrain_noise
reshuffle: false
steps: 200000
overrides: [train.minutes=25, train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
            model.node_displacement=false, train.valid_every=250, train.valid_trajectories=10,
            train.checkpoint_every=250, train.log_every=50, train.valid_batch=8]
evaluate: [valid]
evaluate_limit: 55
evaluate_batch: 8  # trajectories rolled out together when scoring (the same numbers, faster)
models: {sgunet: sgunet_abcd}
grid:
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [0], tag: n5e4}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [0], tag: n2e3, overrides: [data.noise_std=0.002]}
