# Table 1 row: sgunet_deforming_plate. Paper: 894918 parameters, mesh receptive field 29.
name: sgunet_deforming_plate
paper:
  table1_parameters: 894918
  table1_receptive_field: 29
data:
  scenario: deforming_plate
  contact_radius: 0.05
  noise_std: 0.0004
model:
  type: sgunet
  encoder_steps: 4
  gunet_steps: 2
  ratios:
  - 4
  - 2
  dim: 3
  latent: 64
  hidden_layers: 2
train:
  batch_size: 16
  steps: 500000
  lr: 0.0001
  lr_final: 1.0e-06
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
