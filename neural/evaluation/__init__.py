"""Evaluation: metrics, formal checks of generated trajectories, run comparison, plots."""
