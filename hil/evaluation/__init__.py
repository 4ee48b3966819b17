"""Evaluation of perception stages against the HIL world's ground truth (never used on-robot)."""
