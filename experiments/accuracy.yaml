name: accuracy
description: >
  Training recipes against error accumulation: SguNet (and the MGN baseline, tags mgn*) on freshly generated 2D plates
  with the continuity rule (150 / 20 / 20 trajectories, 50 steps, stored splits, not reshuffled).
  2,000 steps at batch 8 per run; validation rollout RMSE on all 20 validation trajectories every
  250 steps; recipes are compared on validation only, test RMSE is reported for the chosen one.
command: sgunet experiment experiments/accuracy.yaml
data: data/accuracy2d
generate: {scenario: deformable_plate, splits: {train: 150, valid: 20, test: 20}, seed: 11}
out: results/accuracy
runs_dir: runs/accuracy
reshuffle: false
steps: 2000
# the first recipe ("old") in full, so that the rows stay what they were when the configs' defaults change
overrides: [train.batch_size=8, train.valid_every=250, train.valid_trajectories=20, train.checkpoint_every=250,
            train.log_every=50, train.lr=3.0e-4, train.lr_final=3.0e-5, train.lr_warmup=0,
            train.lr_schedule=exponential, data.noise_std=0.001, model.node_displacement=true]
evaluate: [valid, test]
models: {sgunet: sgunet_deformable_plate, mgn: mgn_deformable_plate}
grid:
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: old}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: lr1e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: lr1e3tn4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, data.time_noise=4]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: lr1e3nodisp,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: pf1,
     overrides: [train.pushforward=1, train.pushforward_after=250]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: tn2nodisp,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, data.time_noise=2]}
  # smooth (low-frequency) input noise on top of the default recipe: rollout drift is smooth, not per-node white
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: sn2,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, data.smooth_noise_std=0.002]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: sn5,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, data.smooth_noise_std=0.005]}
  # receptive field: one pooling stage of ratio 4 or 8 instead of 2 (same weights, 569,540 parameters;
  # mesh receptive field 15 / 27 instead of Table 1's 9) on top of the default recipe
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[4]"]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]"]}
  # one-step accuracy probes on top of the default recipe: the model is underfit (one-step relative
  # error ~0.45 on clean validation inputs at 2,000 steps): a higher peak LR, or less input noise
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: lr2e3,
     overrides: [train.lr=2.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: n1e4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0001, model.node_displacement=false]}
  # the last step's motion x^t - x^{t-1} as node inputs (model.history, beyond the paper): on the
  # validation plates repeating the true last step predicts the next one better than the models
  # above do from one state (experiments/one_step_error.py: repeat_last_step_relative_error)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: hist8,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]", model.history=true]}
  # history plus pushforward: the model's own last step as the input motion (as in a rollout)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: hist8pf,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]", model.history=true,
                 train.pushforward=1, train.pushforward_after=250]}
  # a second pooling stage (ratios 8 then 4: mesh receptive field 99) or a wider latent (128) on top of r8
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8x4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8, 4]"]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8w128,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]", model.latent=128]}
  # the models underfit (one-step error on training plates as on validation plates): less input noise on top of r8
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0001, model.node_displacement=false, "model.ratios=[8]"]}
  # history with noise on x^{t-1} only (data.history_noise_std, about two thirds of the per-step motion):
  # the model learns not to trust its last step blindly, as a rollout's own last step is wrong
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: hist8hn,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]", model.history=true,
                 data.history_noise_std=0.001]}
  # a moving average of the weights (train.ema_decay, Polyak averaging) on top of r8: validation
  # swings up to 2.5x between neighbouring checkpoints, and the noise of single steps is what an average removes
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8ema,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]", train.ema_decay=0.999]}
  # edge inputs with each edge's change x_ij^t - x_ij^0 | |x_ij^t| - |x_ij^0| (model.edge_strain):
  # the model underfits its training steps (normalised loss 0.5 on clean training inputs), and the
  # local deformation is only a small difference of the two large position columns it sees otherwise
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8strain,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false, "model.ratios=[8]", model.edge_strain=true]}
  # more input noise (0.001 instead of 0.0003) on top of r8 (less, 0.0001, was worse: r8n1e4), and
  # with the edge-strain inputs, which fit the training steps better but roll out worse at 0.0003
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]"]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8strainn1e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]", model.edge_strain=true]}
  # more noise still (0.003) on top of r8: 0.001 was far better than 0.0003 (r8n1e3)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n3e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.003, model.node_displacement=false, "model.ratios=[8]"]}
  # input noise 0.001 on Table 1's pooling ratio 2 (the Table 1 config still has 0.0003: r8n1e3 was
  # measured on ratio 8 only), and 0.002 on ratio 8 (0.001 was far better than 0.0003, 0.003 worse)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: n1e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n2e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.002, model.node_displacement=false, "model.ratios=[8]"]}
  # pushforward (one unrolled step without gradient, from step 250) on the best recipe r8n1e3: the
  # old recipe's pf1 ran only before the batching fix; error growth along the rollout is its target
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3pf,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]",
                 train.pushforward=1, train.pushforward_after=250]}
  # the MGN baseline (Table 1's MGN config) with its input noise of 0.0003 and with SguNet's 0.001
  # (n1e3): Table 1 compares the two models, so each gets the noise its own validation picks
  - {models: [mgn], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: mgnn3e4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.0003, model.node_displacement=false]}
  - {models: [mgn], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: mgnn1e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false]}
  # noise level drawn per sample (data.noise_draw=uniform) on the best recipe r8n1e3: a model trained
  # on one level "corrects" noise that a clean input does not have (its RMSE@1 floor, 0.0002 where
  # the plate is still at rest); up to 0.002 (mean 0.001, r8n1e3's level) and up to 0.003
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8u2e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.002, data.noise_draw=uniform, model.node_displacement=false, "model.ratios=[8]"]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8u3e3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.003, data.noise_draw=uniform, model.node_displacement=false, "model.ratios=[8]"]}
  # longer pushforward (4 or 8 unrolled steps without gradient, from step 250) on r8n1e3: the rollout
  # error is a steady drift (error-growth cosine 0.91, rollout_diagnostic.py); one unrolled step shows
  # the model an error of ~0.0002, below the input noise, so r8n1e3pf could not teach it to correct drift
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3pf4,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]",
                 train.pushforward=4, train.pushforward_after=250]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3pf8,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]",
                 train.pushforward=8, train.pushforward_after=250]}
  # smooth input noise (data.smooth_noise_std: a field zero on the clamp and kinematic nodes, RMS drawn
  # from [0, std]) on the best recipe r8n1e3: its rollout error is a coherent drift (consecutive error
  # increments' cosine 0.93), a field that white noise of 0.001 never shows it. On Table 1's ratio-2
  # model smooth noise of 0.005 cut rmse_50 / rmse_1 from 63 to 36 (sn5 against lr1e3nodisp)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3sn3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]", data.smooth_noise_std=0.003]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3sn6,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]", data.smooth_noise_std=0.006]}
  # unrolled training (train.unroll: the loss of 2 or 3 consecutive steps of the model's own
  # rollout, gradient through all of them, from step 250) on r8n1e3: pushforward's stop-gradient
  # shows the model its own error but cannot teach the earlier step to avoid it; the drift is one
  # systematic error repeated step after step, which a loss over several steps charges to that step
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3u2,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]",
                 train.unroll=2, train.unroll_after=250]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3u3,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]",
                 train.unroll=3, train.unroll_after=250]}
  # no gradient clipping (train.grad_clip 1000 instead of 1.0) on r8n1e3: at the end of training every
  # batch's gradient norm is above the clip (experiments/gradient_norms.py on r8n1e3u2's best
  # checkpoint: results/accuracy/gradient_norms_s1_r8n1e3u2.json), and under Adam a clip on every step
  # gives each batch the same weight whatever its loss: the batches where the plate moves most count
  # no more than those where it rests
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3noclip,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]", train.grad_clip=1000.0]}
  # the displacement from rest x^{t+1} - x^0 as the target instead of the step x^{t+1} - x^t
  # (model.target=displacement) on r8n1e3: the plate is hyperelastic and frictionless and its stored
  # path continuous, so each state is a function of the obstacle's position; a model that predicts
  # the state itself, not its change, need not carry an error from one step into the next (every
  # recipe above drifts steadily: error-increment cosine 0.91, no self-correction)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3abs,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]", model.target=displacement]}
  # r8n1e3 once more (3 seeds) now that each validation also records the RMSE over the first 1, 10
  # and 50 steps: how rmse_50 / rmse_1 moves while the model trains (the one accuracy target
  # that no recipe meets)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3h,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]"]}
  # the edge vector after the prescribed step (model.edge_lookahead) on r8n1e3: the step's load is
  # where the obstacle goes next, which r8n1e3's encoder sees only at the obstacle's mesh nodes, some
  # hops from the plate, while its element processor runs on contact edges of the current positions;
  # the one-step fit is the weak part of every recipe (relative step error ~0.47, 0.34 next to the obstacle)
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2, 3], tag: r8n1e3la,
     overrides: [train.lr=1.0e-3, train.lr_final=1.0e-5, train.lr_warmup=100, train.lr_schedule=cosine,
                 data.noise_std=0.001, model.node_displacement=false, "model.ratios=[8]", model.edge_lookahead=true]}
