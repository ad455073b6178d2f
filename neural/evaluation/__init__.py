"""Evaluation: metrics, formal checks of generated trajectories, the phrasing suite, plots
(comparing whole runs is :mod:`ltlkit.neural.reports`, above the trained-model layer)."""
