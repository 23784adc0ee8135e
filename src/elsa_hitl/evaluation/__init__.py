"""Evaluation against ground truth: the block environment, and (next) the closed-loop study.

The only package besides the simulator that may use the truth oracle (`elsa_hitl.sim.truth`).
"""
