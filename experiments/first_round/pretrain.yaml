name: pretrain
description: >
  Pre-training of SguNet (sgunet_abcd.yaml) and MGN (mgn_abcd.yaml) on ABCD-mini, our scaled-down
  ABCD: 450 pair simulations (405/22/23) from a pool of 40 procedural base geometries, element size
  0.2 (a few hundred to ~1,000 vertices per pair, vs the paper's 4,445), 20 load steps. Scaled down:
  800 training steps at the paper's batch sizes (4 and 2); the paper trains 1M steps on 20,000 simulations.
command: sgunet experiment experiments/first_round/pretrain.yaml
data: data/abcd_mini
generate: {scenario: abcd, splits: {train: 405, valid: 22, test: 23}, seed: 0, options: {pool_size: 40, element_size: 0.2}}
out: results/first_round/pretrain
runs_dir: runs/first_round/pretrain
reshuffle: false
steps: 800
overrides: [train.valid_every=200, train.valid_trajectories=8, train.checkpoint_every=100, train.log_every=50,
            train.lr=3.0e-4, train.lr_final=3.0e-5]
evaluate: [valid, train]
evaluate_limit: 22
models: {sgunet: sgunet_abcd, mgn: mgn_abcd}
grid:
  - {models: [sgunet, mgn], methods: [scratch], fractions: [1], seeds: [0]}
