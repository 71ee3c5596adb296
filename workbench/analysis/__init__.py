"""Analyses: workspace, conditioning, singularities, trajectories, dynamics. Pure numpy."""
