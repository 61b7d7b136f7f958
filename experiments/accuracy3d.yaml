name: accuracy3d
description: >
  The 3D accuracy target, scaled to one core-hour: SguNet (sgunet_deforming_plate, Table 1 row) with
  the 2D default recipe (warm-up + cosine LR from 1e-3, no x^t - x^0 node features, bf16 autocast where the CPU has native bf16: precision auto;
  the recorded runs ran bf16 on a CPU with AVX512-BF16)
  on freshly generated 3D deforming plates with the continuity rule: 60 / 10 / 10 trajectories of 50
  load steps over the full actuator path, plate meshes of target_vertices 500 (~1,000 vertices with
  the actuator). 2,500 steps at batch 2; validation on 5 trajectories every 500 steps; test RMSE on
  all 10 test plates next to the rest and rigid-follow predictors.
command: sgunet experiment experiments/accuracy3d.yaml --jobs 1
data: data/accuracy3d
generate: {scenario: deforming_plate, splits: {train: 60, valid: 10, test: 10}, seed: 21, steps: 50,
           options: {target_vertices: 500}}
out: results/accuracy3d
runs_dir: runs/accuracy3d
reshuffle: false
steps: 2500
overrides: [train.batch_size=2, train.valid_every=500, train.valid_trajectories=5, train.checkpoint_every=250,
            train.log_every=50, train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100,
            train.lr_schedule=cosine, model.node_displacement=false, train.precision=auto]
evaluate: [test]
models: {sgunet: sgunet_deforming_plate}
grid:
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: default}
