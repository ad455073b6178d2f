"""ltlkit.neural: datasets, encoders, fusion transformer, decoders, adversarial generator,
training and metrics. Needs the ``neural`` extra (torch)."""
