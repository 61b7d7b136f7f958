"""sgunet: pre-trainable, transferable learned simulators on meshes (SguNet and MeshGraphNets)."""
__version__ = "0.1.0"
