"""Training stage: the three CVAE grasp generators, the encoder pretraining, the score labels
and the context-aware score function (paper Section 4.3)."""
