"""The Hydra tasks: one module per `task=` (evaluate, export, identify, monitor)."""
