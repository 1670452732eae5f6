"""Input and output: scene files, JSON, mesh export, plots."""
