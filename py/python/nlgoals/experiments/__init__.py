"""Whole experiments, one command each (``nlgoals reproduce gmg|tabletop``), over the stages they
share (``stages``)."""
