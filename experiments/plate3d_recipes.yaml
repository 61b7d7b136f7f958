name: plate3d_recipes
description: >
  Which 3D recipe makes the plate bend, chosen on validation only: SguNet (sgunet_deforming_plate,
  Table 1 row) with the 2D recipe (warm-up + cosine LR from 1e-3 to 1e-5, no x^t - x^0 node
  features) on freshly generated 3D deforming plates of 100 load steps (the same length for training
  and evaluation; plate meshes of target_vertices 500), 120 / 20 / 20 trajectories, 45 minutes of
  one core per run at batch 2. Screened on one seed, then a second seed for the rows that decide.
  Rows: the default; no edges among clamped nodes (data.clamped_edges=false, as BSMS-GNN); input
  noise of about one load step (0.0015: the free nodes move 0.0009-0.0016 RMS per step of these
  plates; the 2D study found noise near one step best) and of MeshGraphNets' deforming-plate scale
  (0.003) instead of the default 0.0004. The noise of one step bent the plate where the default
  crumpled, so it got a second seed and the remaining levers are measured on top of it (the last
  step's motion as input, best on one seed, gets a second seed and the fine-tuned row): one pooling
  stage of ratio 8 instead of [4, 2]; the loss on
  relative motion along mesh edges (train.edge_loss=1: the errors that crumple a thin plate differ
  between neighbours); the last step's motion x^t - x^{t-1} as node inputs (model.history, with
  noise on x^{t-1} of about two thirds of a step, data.history_noise_std=0.0012: on the default
  run's validation plates repeating the true last step is a 0.08 relative one-step error against
  the model's 0.44, results/plate3d_recipes/diagnostics/). On top of the history, time noise
  (data.time_noise=3: the plate's nodes, and their last step, from a step up to 3 before or after
  the actuator's): the 2-hour history model's rollouts fall behind the truth from the first
  contact on (its steps there are shorter than the true ones, from the true state too) and its actuator
  sinks into the plate, states that a plate at equilibrium with the actuator never shows in
  training (results/plate3d_recipes/diagnostics/rollout_plate3d_history.json). Then the same recipe fine-tuned from the
  ABCD pre-training (experiments/pretrain.yaml, Uniform mapping) against from scratch: the shipped
  3D model starts from whichever validation prefers. Scored on all 20 validation plates only (the recipe is chosen there; the
  test split is left for the final numbers), next to the trivial predictors, with the mesh-edge
  strain error beside the position RMSE. Two levers aimed at that lag at the first contact, on top of
  the noise of one step: each edge's vector after the actuator's prescribed step as edge inputs
  (model.edge_lookahead: on a contact edge, how far the actuator would sink into the plate if the
  plate did not give way), and the node loss weighted 10 times higher where contact edges end
  (train.contact_weight=10: the few nodes where the load enters). The pooling of ratio 8 and the
  contact weight, the best two rows on their first seed, together. Then a lever for a more precise
  single step (the 2-hour lookahead model's strain error after one step from the true state is already
  0.73x the true strains' RMS): on top of the lookahead, the last step's motion as input and the
  change of the step as target (model.target=step_change, MeshGraphNets' acceleration target:
  under the steadily moving actuator consecutive steps are nearly alike, so the target is small),
  beside the lookahead's second seed; and, on top of the lookahead, a target that undoes only 30% of
  the input noise (data.noise_correction=0.3; MeshGraphNets' cloth: 10%): with the whole noise in the
  target, the noise makes up most of the target's variance and the model learns the true step less
  precisely. That target gave the lowest position error and twice the strain error, so a share
  between the two (data.noise_correction=0.6) on top of the lookahead, which on its first seed
  lowered both and got a second seed; and the contact weight's second seed. Then, for the 2-hour
  lookahead model's strain error after its first step on a plate still at rest (0.0051 where the true strains
  are 0; the guess: a model that only ever saw noisy inputs undoes noise that a clean input lacks), each
  sample's input-noise std drawn from [0, 0.003] (data.noise_draw=uniform, the same mean std as the
  noise of one step, clean inputs included) on top of the lookahead; worse than the lookahead on
  the 20 validation plates, with the same strain error after the first step, so no second seed.
  The strain error after that first step sits mostly in the part of the step's error that changes
  from node to node, so one pass of neighbour smoothing of the decoded motion
  (model.output_smoothing=1, a weightless smoothness prior) on top of the lookahead; it doubled
  the strain error, so no second seed. Then the loss on relative motion along mesh edges per unit of
  rest length, on top of the lookahead (train.edge_loss=1 with train.edge_loss_per_length=true: the
  error of the displacement gradient, which the strain error sees; the edges through the plate's
  thickness carry 46% of the shipped model's squared strain error), two seeds
  beside the lookahead's two. Then the input noise of about half a step (data.noise_std=0.0008) on top of the
  lookahead: one step from the true state leaves the shipped model's plate strained 0.004-0.005 at every load
  step (a true step changes the strains by 0.0001), and across the rows the strain error after the first step
  falls with the share of the noise the target undoes (30%: 0.003; 100%: 0.005-0.006), so a target whose noise
  to undo is smaller, undone in full, may give the step that precision without the 30% row's weak pull back
  towards the true states. Then pushforward on top of the lookahead (train.pushforward=1 from step 500, Brandstetter et
  al. 2022): each training input is the model's own step, without gradient, from the noisy true state before it, and
  the target is the true next state, so the model learns to undo the rough errors its own steps leave, which white
  input noise does not look like (the 2D study found no gain, but its rollouts drifted smoothly rather than roughening); its strain error is above both seeds of the
  lookahead's and its 45 minutes held 40% fewer steps, so no second seed. Then each edge's change since rest as
  edge inputs (model.edge_strain: x_ij^t - x_ij^0 and |x_ij^t| - |x_ij^0|) on top of the lookahead: two independently
  trained models share much of one step's strain error (experiments/ensemble_step.py), and an edge's strain is a
  difference of two edge inputs a thousand times larger than the strain a step changes, which the network has to
  take apart to that precision; its first step is a little more precise than the lookahead's and its rollouts are
  not, so no second seed.
command: sgunet experiment experiments/plate3d_recipes.yaml
data: data/plate3d_v2
generate: {scenario: deforming_plate, splits: {train: 120, valid: 20, test: 20}, seed: 31, steps: 100,
           options: {target_vertices: 500}}
out: results/plate3d_recipes
runs_dir: runs/plate3d_recipes
reshuffle: false
steps: 100000
overrides: [train.minutes=45, train.batch_size=2, train.valid_every=500, train.valid_trajectories=5,
            train.checkpoint_every=250, train.log_every=50, train.valid_batch=4, train.lr=1.0e-3, train.lr_final=1.0e-5,
            train.lr_warmup=100, train.lr_schedule=cosine, model.node_displacement=false]
evaluate: [valid]
evaluate_batch: 4  # trajectories rolled out together when scoring (the same numbers, faster)
models: {sgunet: sgunet_deforming_plate}
pretrained: {sgunet: abcd-mini}  # shipped from experiments/pretrain.yaml
pictures: {model: sgunet, seed: 1, tags: [default, noclamp, noise15e4, noise15e4_history, noise15e4_history_time3, noise3e3, noise15e4_edgeloss, noise15e4_pool8, noise15e4_lookahead, noise15e4_contact, noise15e4_pool8_contact]}
grid:
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: default}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noclamp, overrides: [data.clamped_edges=false]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2], tag: noise15e4, overrides: [data.noise_std=0.0015]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2], tag: noise15e4_history,
     overrides: [data.noise_std=0.0015, model.history=true, data.history_noise_std=0.0012]}
  - {models: [sgunet], methods: [uniform], fractions: [1], seeds: [1], tag: noise15e4_history,
     overrides: [data.noise_std=0.0015, model.history=true, data.history_noise_std=0.0012]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_history_time3,
     overrides: [data.noise_std=0.0015, model.history=true, data.history_noise_std=0.0012, data.time_noise=3]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise3e3, overrides: [data.noise_std=0.003]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_edgeloss,
     overrides: [data.noise_std=0.0015, train.edge_loss=1.0]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_pool8,
     overrides: [data.noise_std=0.0015, "model.ratios=[8]"]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_lookahead,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_contact,
     overrides: [data.noise_std=0.0015, train.contact_weight=10]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_pool8_contact,
     overrides: [data.noise_std=0.0015, "model.ratios=[8]", train.contact_weight=10]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [2], tag: noise15e4_lookahead,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_lookahead_stepchange,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, model.history=true, data.history_noise_std=0.0012,
                 model.target=step_change]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_lookahead_correct03,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, data.noise_correction=0.3]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2], tag: noise15e4_lookahead_correct06,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, data.noise_correction=0.6]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [2], tag: noise15e4_contact,
     overrides: [data.noise_std=0.0015, train.contact_weight=10]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise3e3u_lookahead,
     overrides: [data.noise_std=0.003, data.noise_draw=uniform, model.edge_lookahead=true]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_lookahead_smooth1,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, model.output_smoothing=1]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1, 2], tag: noise15e4_lookahead_edgelength,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, train.edge_loss=1.0, train.edge_loss_per_length=true]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise8e4_lookahead,
     overrides: [data.noise_std=0.0008, model.edge_lookahead=true]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_lookahead_pushforward,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, train.pushforward=1, train.pushforward_after=500]}
  - {models: [sgunet], methods: [scratch], fractions: [1], seeds: [1], tag: noise15e4_lookahead_strain,
     overrides: [data.noise_std=0.0015, model.edge_lookahead=true, model.edge_strain=true]}
