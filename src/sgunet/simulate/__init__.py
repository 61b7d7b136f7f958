"""Inference: the simulator (model + normalisers), its device and precision, rollouts, metrics and
the trivial predictors, checkpoints and shipped models, and scoring a model on a data set."""
