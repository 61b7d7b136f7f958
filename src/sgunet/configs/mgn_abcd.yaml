# Table 1 row: mgn_abcd. Paper: 1053766 parameters, mesh receptive field 18.
name: mgn_abcd
paper:
  table1_parameters: 1053766
  table1_receptive_field: 18
data:
  scenario: abcd
  contact_radius: 0.15
  noise_std: 0.0005
model:
  type: mgn
  encoder_steps: 5
  processor_steps: 13
  dim: 3
  latent: 64
  hidden_layers: 2
train:
  batch_size: 2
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
