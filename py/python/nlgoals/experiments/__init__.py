"""Whole experiments, one command each (``nlgoals reproduce ...``)."""
