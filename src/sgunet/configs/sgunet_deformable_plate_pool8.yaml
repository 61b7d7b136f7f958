# SguNet for 2D plates with one pooling stage of ratio 8 instead of Table 1's 2: the same weights
# (a pooling ratio has none), a mesh receptive field of 27 instead of 9 (sgunet info). The most
# accurate 2D model measured: results/accuracy/report.md, row r8 against row lr1e3nodisp (the
# Table 1 row with the same recipe), then row r8n1e3 (more input noise) against r8, 3 seeds each,
# chosen on validation (the Table 1 row has the same input noise since row n1e3). Table 1
# reproductions use sgunet_deformable_plate.
name: sgunet_deformable_plate_pool8
data:
  scenario: deformable_plate
  contact_radius: 0.12
  noise_std: 0.001  # results/accuracy/report.md, row r8n1e3 against r8 (0.0003): chosen on validation, 3 seeds
model:
  type: sgunet
  encoder_steps: 2
  gunet_steps: 2
  ratios:
  - 8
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
