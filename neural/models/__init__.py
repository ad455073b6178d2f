"""The neural models: configs, modality encoders, fusion transformer, decoders and the GAN."""
