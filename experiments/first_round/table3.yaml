name: table3
description: >
  Table 3 of the paper on our generated 3D deforming plate, scaled down: 120/20/20 trajectories of
  100 load steps (the paper: 1000/100/100 of 400 steps), SguNet {scratch, FT Uniform} x
  {all, 1/4, 1/8} x 3 seeds and MGN {scratch, FT Uniform} at 1/8, fine-tuned from the ABCD-mini checkpoints of experiments/pretrain.yaml.
  Plate meshes of 640 vertices on average (target_vertices 500, plus ~200 actuator vertices; the paper: ~1,270 in all). Batch 2 and 300 steps per run (the
  paper trains 500k steps at batch 16), validation on 3 trajectories every 100 steps, test RMSE on the first 10
  of the 20 reshuffled test trajectories.
command: sgunet experiment experiments/first_round/pretrain.yaml && sgunet experiment experiments/first_round/table3.yaml
data: data/plate3d
generate: {scenario: deforming_plate, splits: {train: 120, valid: 20, test: 20}, seed: 0, steps: 100,
           options: {target_vertices: 500}}
out: results/first_round/table3
runs_dir: runs/first_round/table3
steps: 300
overrides: [train.batch_size=2, train.valid_every=100, train.valid_trajectories=3, train.checkpoint_every=100,
            train.log_every=25, train.lr=3.0e-4, train.lr_final=3.0e-5]
evaluate: [test]
evaluate_limit: 10
models: {sgunet: sgunet_deforming_plate, mgn: mgn_deforming_plate}
pretrained: {sgunet: runs/first_round/pretrain/sgunet_scratch_f1_s0/best.pt, mgn: runs/first_round/pretrain/mgn_scratch_f1_s0/best.pt}
grid:
  - {models: [sgunet], methods: [scratch, uniform], fractions: [1, 4, 8], seeds: [1, 2, 3]}
  # MGN seed by seed, so that each finished pair of runs compares scratch and fine-tuned on one seed
  - {models: [mgn], methods: [scratch, uniform], fractions: [8], seeds: [1]}
  - {models: [mgn], methods: [scratch, uniform], fractions: [8], seeds: [2]}
  - {models: [mgn], methods: [scratch, uniform], fractions: [8], seeds: [3]}
