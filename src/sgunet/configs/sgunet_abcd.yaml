# Table 1 row: sgunet_abcd. Paper: 719686 parameters, mesh receptive field 35.
name: sgunet_abcd
paper:
  table1_parameters: 719686
  table1_receptive_field: 35
data:
  scenario: abcd
  contact_radius: 0.15
  noise_std: 0.0005
model:
  type: sgunet
  encoder_steps: 3
  gunet_steps: 1
  ratios:
  - 4
  - 2
  - 2
  dim: 3
  latent: 64
  hidden_layers: 2
train:
  batch_size: 4
  steps: 1000000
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
