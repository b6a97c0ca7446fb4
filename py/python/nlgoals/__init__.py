"""nlgoals: goal misgeneralization with natural-language task specification.

The Python side of the toolkit over the Rust core in ``nlgoals_rs``: the torch models
(``models``, ``backbones``), data and features (``data``, ``features``), training (``train``),
evaluation (``eval``), whole experiments (``experiments``) and the ``nlgoals`` command (``cli``),
layered in that order above the neutral helpers (``config``, ``frames``, ``checkpoint``, ``atomic``,
``reproducibility``); ``tests/test_layering.py`` holds the order.
"""

import os as _os

# MKL's conditional numerical reproducibility: without it MKL may take alignment-dependent code
# paths, so equal inputs at another address can give other bits. MKL reads this once, at its first
# call, hence here, before any nlgoals code runs (``nlgoals.reproducibility``).
_os.environ.setdefault("MKL_CBWR", "AUTO")

__all__: list[str] = []
