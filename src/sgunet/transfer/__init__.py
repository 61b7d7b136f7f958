"""Transfer learning: Uniform / First-N mapping between differently sized models, L2-SP penalty."""
from .mapping import first_n_map, transfer_weights, uniform_map
from .regularization import L2SP

__all__ = ["first_n_map", "transfer_weights", "uniform_map", "L2SP"]
