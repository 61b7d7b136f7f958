"""Pictures: rollouts next to ground truth (PNG, GIF) and validation curves."""
