name: table3
description: >
  Table 3 of the paper on our generated 3D deforming plate, scaled down, with the 3D recipe chosen
  on validation by experiments/plate3d_recipes.yaml (input noise of about one load step, 0.0015;
  each edge's vector after the actuator's prescribed step as edge inputs, model.edge_lookahead:
  the lowest validation RMSE of the study at its end and at equal steps on its first seed; warm-up + cosine LR from
  1e-3 to 1e-5; no x^t - x^0 node features): {MGN, SguNet} (Table 1 rows)
  x {scratch, FT Uniform} x {all, 1/4, 1/8} of the 120 training plates x 3 seeds, fine-tuned from
  the shipped ABCD-mini checkpoints (abcd-mini, abcd-mini-mgn: experiments/pretrain.yaml). The same data as the recipe study
  (120 / 20 / 20 plates of 100 load steps, target_vertices 500), its splits kept (reshuffle: false)
  so that the test plates stay unseen by the recipe choice. Each run: 1,500 steps at batch 2 (the
  paper: 500k at batch 16), validation on 5 plates every 250 steps, the best-validation checkpoint
  scored on all 20 test plates.
command: sgunet experiment experiments/table3.yaml
data: data/plate3d_v2
generate: {scenario: deforming_plate, splits: {train: 120, valid: 20, test: 20}, seed: 31, steps: 100,
           options: {target_vertices: 500}}
out: results/table3
runs_dir: runs/table3
reshuffle: false
steps: 1500
overrides: [train.batch_size=2, train.valid_every=250, train.valid_trajectories=5, train.checkpoint_every=250,
            train.log_every=50, train.valid_batch=4, train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100,
            train.lr_schedule=cosine, model.node_displacement=false, data.noise_std=0.0015,
            model.edge_lookahead=true]
evaluate: [test]
evaluate_batch: 4  # trajectories rolled out together when scoring (the same numbers, faster)
models: {sgunet: sgunet_deforming_plate, mgn: mgn_deforming_plate}
pretrained: {sgunet: abcd-mini, mgn: abcd-mini-mgn}  # shipped from experiments/pretrain.yaml
pictures:  # per fraction: scratch and Uniform beside the ground truth, from a seed whose checkpoints were kept
  - {model: sgunet, seed: 2, fractions: [8]}
  - {model: sgunet, seed: 3, fractions: [1]}  # the Uniform run only: the scratch checkpoint was not kept
  - {model: mgn, seed: 2, fractions: [4]}  # MGN from scratch only: no SguNet run of 1/4 kept its checkpoints
  - {model: mgn, seed: 1}  # MGN FT-Uniform only, at every fraction: the scratch checkpoints of seed 1 were not kept
grid:
  # seed by seed, so that each finished block compares scratch and fine-tuned on the same seeds
  - {models: [sgunet, mgn], methods: [scratch, uniform], fractions: [8, 4, 1], seeds: [1]}
  - {models: [sgunet, mgn], methods: [scratch, uniform], fractions: [8, 4, 1], seeds: [2]}
  - {models: [sgunet, mgn], methods: [scratch, uniform], fractions: [8, 4, 1], seeds: [3]}
