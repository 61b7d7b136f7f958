"""Neural networks: layers (MLP, Graph-Net block, Processor) and models (SguNet, MeshGraphNets)."""
from .factory import build_model, input_sizes, parameter_count, receptive_field
from .mgn import MeshGraphNet
from .sgunet import SguNet

__all__ = ["build_model", "input_sizes", "parameter_count", "receptive_field", "MeshGraphNet", "SguNet"]
