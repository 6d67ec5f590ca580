"""Where every random draw comes from: one ``numpy.random.Generator`` per use, derived from the base seed."""

from __future__ import annotations

import numpy as np


def stage_rng(config, *names: object) -> np.random.Generator:
    """A Generator for one use (a stage and its parameters), derived from ``config.seed`` and the names."""
    words = [config.seed] + [int.from_bytes(str(n).encode(), "little") % (2**32) for n in names]
    return np.random.default_rng(np.random.SeedSequence(words))
