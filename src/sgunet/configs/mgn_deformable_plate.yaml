# Table 1 row: mgn_deformable_plate. Paper: 553156 parameters, mesh receptive field 8.
name: mgn_deformable_plate
paper:
  table1_parameters: 553156
  table1_receptive_field: 8
data:
  scenario: deformable_plate
  contact_radius: 0.12
  noise_std: 0.001  # results/accuracy/report.md, row mgnn1e3 against mgnn3e4 (0.0003): chosen on MGN's own validation, 3 seeds
model:
  type: mgn
  encoder_steps: 2
  processor_steps: 6
  dim: 2
  latent: 64
  hidden_layers: 2
  node_displacement: false  # best validation rollout RMSE without the x^t - x^0 node features
train:
  batch_size: 8
  steps: 20000
  # recipe chosen on the validation split: results/accuracy/report.md (row lr1e3nodisp)
  lr: 0.001
  lr_final: 1.0e-05
  lr_warmup: 100
  lr_schedule: cosine
  grad_clip: 1.0
  loss_on_elements: true
  valid_every: 1000
  valid_trajectories: 10
  log_every: 50
  checkpoint_every: 500
  seed: 0
transfer:
  mapping: uniform
  l2sp: 0.0
  keep_io: false
