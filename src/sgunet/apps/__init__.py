"""Applications built on the library: the end-to-end demo and the experiment grids (Tables 2-3)."""
