"""nlgoals: goal misgeneralization with natural-language task specification.

The Python side of the toolkit (command line, and later the torch models, training and evaluation)
over the Rust core in ``nlgoals_rs``.
"""

__all__: list[str] = []
