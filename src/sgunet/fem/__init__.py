"""Finite-element data generator: Neo-Hookean quasi-static contact (NumPy/SciPy, gmsh; no torch)."""
