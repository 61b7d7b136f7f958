"""Training, rollout evaluation, metrics and checkpoints."""
