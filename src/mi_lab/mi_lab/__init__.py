"""The offline lab: the in-process closed loop, the FDM tracker, the paper's experiments, the
Monte Carlo and pruning, the library and connection builders, and their commands."""
