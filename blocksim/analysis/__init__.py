"""What is computed from runs: sweeps and their metrics, the laws a diagram implies, dask chunks."""
