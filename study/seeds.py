"""One protocol seed drives every random generator.

Each stage gets its own integer seed derived from the protocol seed and the
stage name, and code inside a stage derives further generators from that seed
and stable string keys (an experiment name, a participant id), never from the
order in which things happen to run. Reordering or parallelising work therefore
never changes a result.
"""

from __future__ import annotations

import hashlib

import numpy as np


def _key_to_int(key: str | int) -> int:
    if isinstance(key, int):
        if key < 0:
            raise ValueError("seed keys must be non-negative")
        return key
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")


def derive_seed(seed: int, *keys: str | int) -> int:
    """Derive a 63-bit integer seed from ``seed`` and a sequence of keys.

    Examples
    --------
    >>> derive_seed(7, "schedule") == derive_seed(7, "schedule")
    True
    >>> derive_seed(7, "schedule") != derive_seed(7, "dataset")
    True
    """
    sequence = np.random.SeedSequence([seed, *(_key_to_int(k) for k in keys)])
    return int(sequence.generate_state(2, dtype=np.uint32).view(np.uint64)[0] >> 1)


def make_rng(seed: int, *keys: str | int) -> np.random.Generator:
    """A numpy Generator for ``seed`` and ``keys`` (see :func:`derive_seed`).

    Examples
    --------
    >>> a = make_rng(7, "screen", "P01").integers(0, 1000, 3)
    >>> b = make_rng(7, "screen", "P01").integers(0, 1000, 3)
    >>> bool((a == b).all())
    True
    """
    return np.random.default_rng(derive_seed(seed, *keys))
