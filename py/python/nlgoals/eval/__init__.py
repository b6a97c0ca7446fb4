"""Evaluation: CLIPT sanity checks (``clipt``) and the goal-misgeneralization test (``gmg``)."""
