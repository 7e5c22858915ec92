"""Smooth motion: minimum-jerk ramps between two positions."""

from __future__ import annotations

import numpy as np

MAX_SLOPE = 1.875
"""Largest slope of :func:`minimum_jerk` (at ``u = 0.5``): a ramp over ``n`` frames
moves at most ``MAX_SLOPE * distance / n`` per frame."""


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 u^3 - 15 u^4 + 6 u^5`` on ``[0, 1]``.

    It starts and ends at rest (zero velocity and acceleration), the shape of
    human reaching and walking-onset movements (Flash & Hogan 1985).

    Examples
    --------
    >>> minimum_jerk(np.array([0.0, 0.5, 1.0])).tolist()
    [0.0, 0.5, 1.0]
    """
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def ramp(start: float, end: float, n: int, *, include_end: bool) -> np.ndarray:
    """``n`` samples of a minimum-jerk move from ``start`` to ``end``.

    ``include_end=False`` samples ``u = 0, 1/n, ..., (n-1)/n`` (the first sample
    is ``start``; the frame after the ramp holds ``end``), ``include_end=True``
    samples ``u = 1/n, ..., 1`` (the last sample is ``end``; the frame before
    holds ``start``).
    """
    steps = np.arange(n, dtype=np.float64) + (1.0 if include_end else 0.0)
    return start + (end - start) * minimum_jerk(steps / n)


def excursion(base: float, offset: float, n: int) -> np.ndarray:
    """``n`` samples of a move out to ``base + offset`` and back to ``base``.

    Out over the 10-40 % of the interval, held, back over the 60-90 %, so the
    person stands at ``base`` at both ends of the interval.
    """
    u = (np.arange(n, dtype=np.float64) + 0.5) / n
    out = minimum_jerk((u - 0.1) / 0.3)
    back = minimum_jerk((u - 0.6) / 0.3)
    return base + offset * (out - back)
