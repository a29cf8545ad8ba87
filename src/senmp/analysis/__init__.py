"""Statistics computed from ensembles and run directories (pure NumPy, no plotting)."""
