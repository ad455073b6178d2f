"""Training: the model-agnostic Trainer, the three pathways' adapters, one run end to end."""
