name: pretrain
description: >
  Pre-training of SguNet (sgunet_abcd) and MGN (mgn_abcd) on ABCD-mini: 1,100 pair simulations
  (990 / 55 / 55) from a pool of 200 procedural base geometries at the scenario's default element
  size (0.15: about 700-1,400 vertices per pair; the paper's ABCD: 4,445), 20 load steps, the
  continuity rule on. The 2D plate's recipe (warm-up and cosine LR from 1e-3 to 1e-5, no x^t - x^0
  node features) at the configs' batch sizes (4 and 2), the LR schedule ending with the budget:
  SguNet for 4 hours of one core (3,473 steps, results/pretrain/runs/sgunet_scratch_f1_s0.json);
  MGN for the same 3,473 steps, as the paper compares the two at equal steps, on two threads, which
  make its step faster than one (benchmarks/threads.py), capped at 165 minutes. Part of MGN's
  training shared the two cores with other jobs, so the cap ended it before those steps (the steps
  column below); its LR schedule, which follows the budget where that is further along than the
  steps, still ran to its end. Scaled down: the paper trains 1M steps on 20,000 pairs.
command: sgunet experiment experiments/pretrain.yaml
data: data/abcd_v2
generate: {scenario: abcd, splits: {train: 990, valid: 55, test: 55}, seed: 2, options: {pool_size: 200}}
out: results/pretrain
runs_dir: runs/pretrain
reshuffle: false
steps: 200000
overrides: [train.minutes=240, train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
            model.node_displacement=false, train.valid_every=500, train.valid_trajectories=10,
            train.checkpoint_every=50, train.log_every=50, train.valid_batch=8]
evaluate: [valid, test, train]
evaluate_limit: 55
evaluate_batch: 8  # trajectories rolled out together when scoring (the same numbers, faster)
models: {sgunet: sgunet_abcd, mgn: mgn_abcd}
grid:
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [0]}
  - {models: [mgn], methods: [scratch], fractions: [1], seeds: [0], threads: 2, steps: 3473, overrides: [train.minutes=165]}
