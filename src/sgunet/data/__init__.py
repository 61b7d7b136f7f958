"""Storage, public formats, normalisation and loaders."""
