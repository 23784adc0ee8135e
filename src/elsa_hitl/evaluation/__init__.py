"""Evaluation against ground truth: the virtual cohort's block environment, tuning strategies
in closed loop and their scores on the noise-free truth (only this package may read it)."""
