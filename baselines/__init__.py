"""Reference FDI baselines (reimplementations of published detectors) for fdi-gym."""
