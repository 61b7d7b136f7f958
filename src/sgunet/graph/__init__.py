"""Heterogeneous mesh graphs and DFS pooling (NumPy), and their batching into torch tensors."""
