"""A simulated participant's looks: the record both attention models draw and the device simulators read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOTHING = -1
"""Target index of a look at nothing (noise, excluded when labelling)."""


@dataclass(frozen=True)
class Looks:
    """A participant's fixation sequence in stimulus time.

    Attributes
    ----------
    start_ms, end_ms : ndarray of float64
        Start and end of each look, in ms from the first frame's onset;
        consecutive looks touch (``end_ms[i] == start_ms[i + 1]``).
    target : ndarray of int64
        Target index, or :data:`NOTHING`.
    """

    start_ms: np.ndarray
    end_ms: np.ndarray
    target: np.ndarray

    def __len__(self) -> int:
        return int(self.target.shape[0])


def looks_from_starts(starts: list[float], targets: list[int], last_end_ms: float) -> Looks:
    """The looks that start at ``starts``, each ending where the next one starts, the last at ``last_end_ms``.

    Examples
    --------
    >>> looks = looks_from_starts([0.0, 250.0, 600.0], [1, NOTHING, 0], 900.0)
    >>> looks.end_ms.tolist(), len(looks)
    ([250.0, 600.0, 900.0], 3)
    """
    start = np.asarray(starts, dtype=np.float64)
    return Looks(start, np.append(start[1:], last_end_ms), np.asarray(targets, dtype=np.int64))
