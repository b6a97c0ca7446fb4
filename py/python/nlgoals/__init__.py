"""nlgoals: goal misgeneralization with natural-language task specification.

The Python side of the toolkit (command line, and later the torch models, training and evaluation)
over the Rust core in ``nlgoals_rs``.
"""

import os as _os

# MKL's conditional numerical reproducibility: without it MKL may take alignment-dependent code
# paths, so equal inputs at another address can give other bits. MKL reads this once, at its first
# call, hence here, before any nlgoals code runs (``nlgoals.reproducibility``).
_os.environ.setdefault("MKL_CBWR", "AUTO")

__all__: list[str] = []
