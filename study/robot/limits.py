"""The head's speed and acceleration limits, checked on every trajectory before the robot moves.

A trajectory (``ALMotion.angleInterpolation``'s keys) is read as the straight lines between
its keys, from the start pose at time 0: each segment's speed is its angle change over its
time, each key's acceleration the change of speed across it over the mean of the two
segments' times. :func:`limit_trajectory` refuses one that exceeds the Nao's joint speeds or
:data:`MAX_ACCELERATION_RAD_S2` in one line naming the file, the joint and the time, or
stretches its times to fit (``study robot play --slow-to-limits``).

The speeds are the Nao's own (``HeadYaw_max_velocity`` 8.26797 rad/s and ``HeadPitch``
7.19407 rad/s in the model, from Aldebaran's NAO joint documentation, "Joints: Head",
doc.aldebaran.com/2-8/family/nao_technical/joints_naov6.html). Aldebaran documents no
acceleration limit; :data:`MAX_ACCELERATION_RAD_S2` is a bound of this project (see there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from study.errors import DataError
from study.robot.scene import HEAD_JOINTS, HeadLimits

MAX_ACCELERATION_RAD_S2 = 50.0
"""The head's acceleration bound, rad/s^2. Aldebaran publishes none; this is twice the gaze
controller's default (``robot.controller.acceleration_rad_s2``, 25 rad/s^2, a 60 deg turn in
0.5 s), so everything the robot stage writes passes and a jump between two keys (a step the
motors would take at full current) does not."""


@dataclass(frozen=True)
class KeyRates:
    """The speeds and accelerations a trajectory's keys imply (see the module's notes).

    Attributes
    ----------
    speed_rad_s : ndarray, shape (N, 2)
        Per segment (start pose to key 0, key 0 to key 1, ...), per joint.
    acceleration_rad_s2 : ndarray, shape (N - 1, 2)
        Per key but the last, per joint.
    """

    speed_rad_s: np.ndarray
    acceleration_rad_s2: np.ndarray


def key_rates(times_s: np.ndarray, angles_rad: np.ndarray, start_rad: np.ndarray) -> KeyRates:
    """Speeds and accelerations of the straight lines between keys, from ``start_rad`` at time 0.

    Examples
    --------
    >>> rates = key_rates(np.array([0.5, 1.0]), np.array([[0.5, 0.0], [2.0, 0.0]]), np.zeros(2))
    >>> rates.speed_rad_s[:, 0].tolist(), rates.acceleration_rad_s2[:, 0].tolist()
    ([1.0, 3.0], [4.0])
    """
    times = np.concatenate([[0.0], np.asarray(times_s, dtype=float)])
    angles = np.vstack([np.asarray(start_rad, dtype=float), np.asarray(angles_rad, dtype=float)])
    spans = np.diff(times)[:, None]
    speed = np.diff(angles, axis=0) / spans
    acceleration = np.diff(speed, axis=0) / ((spans[:-1] + spans[1:]) / 2)
    return KeyRates(np.abs(speed), np.abs(acceleration))


def slowdown(rates: KeyRates, limits: HeadLimits, max_acceleration_rad_s2: float = MAX_ACCELERATION_RAD_S2) -> float:
    """How many times slower the trajectory must play to stay within the limits (1: it already does).

    Stretching every time by ``k`` divides speeds by ``k`` and accelerations by ``k**2``.

    Examples
    --------
    >>> from study.robot.scene import HeadLimits
    >>> limits = HeadLimits(-np.ones(2), np.ones(2), np.array([8.0, 7.0]))
    >>> slowdown(KeyRates(np.array([[16.0, 0.0]]), np.zeros((0, 2))), limits)
    2.0
    """
    speed = float((rates.speed_rad_s / limits.max_velocity_rad_s).max(initial=0.0))
    acceleration = float(rates.acceleration_rad_s2.max(initial=0.0)) / max_acceleration_rad_s2
    return max(1.0, speed, math.sqrt(acceleration))


def check_rates(
    source: str,
    times_s: np.ndarray,
    rates: KeyRates,
    limits: HeadLimits,
    max_acceleration_rad_s2: float = MAX_ACCELERATION_RAD_S2,
) -> None:
    """Refuse rates beyond the limits: one :class:`DataError` line for the worst excess.

    Raises
    ------
    DataError
        ``<source>: HeadYaw would turn at 200.0 rad/s at key 3 (0.125 s), 24.2 times the Nao's
        top speed of 8.27 rad/s; refused before any motion ...``.
    """
    times = np.asarray(times_s, dtype=float)
    speed_ratio = rates.speed_rad_s / limits.max_velocity_rad_s
    acceleration_ratio = rates.acceleration_rad_s2 / max_acceleration_rad_s2
    hint = f"(--slow-to-limits plays it {slowdown(rates, limits, max_acceleration_rad_s2):.2f} times slower)"
    top_speed = [f"the Nao's top speed of {v:.2f} rad/s" for v in limits.max_velocity_rad_s]
    bound = [f"the bound of {max_acceleration_rad_s2:g} rad/s^2"] * len(HEAD_JOINTS)
    # Speed first, then acceleration: each refused at its worst key and joint.
    bounds = (
        (speed_ratio, rates.speed_rad_s, "turn", "rad/s", top_speed),
        (acceleration_ratio, rates.acceleration_rad_s2, "accelerate", "rad/s^2", bound),
    )
    for ratio, value, verb, unit, beyond in bounds:
        if ratio.size and ratio.max() > 1.0:
            key, joint = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            raise DataError(
                f"{source}: {HEAD_JOINTS[joint]} would {verb} at {value[key, joint]:.1f} {unit} at key {key} "
                f"({times[key]:.3f} s), {ratio[key, joint]:.1f} times {beyond[joint]}; refused before any motion {hint}"
            )


def limit_trajectory(
    source: str,
    times_s: np.ndarray,
    angles_rad: np.ndarray,
    start_rad: np.ndarray,
    limits: HeadLimits,
    slow: bool = False,
    max_acceleration_rad_s2: float = MAX_ACCELERATION_RAD_S2,
) -> np.ndarray:
    """The key times, checked against the limits, or stretched to meet them with ``slow``.

    Parameters
    ----------
    source : str
        Names the trajectory in the error line (its file).
    times_s, angles_rad : ndarray
        The keys (shapes (N,) and (N, 2)).
    start_rad : ndarray, shape (2,)
        Where the head is when the trajectory starts.
    limits : HeadLimits
    slow : bool
        Stretch the times by :func:`slowdown` instead of refusing.

    Returns
    -------
    ndarray, shape (N,)
        The times to play (the same unless ``slow`` stretched them).

    Raises
    ------
    DataError
        Without ``slow``, a trajectory beyond the limits (:func:`check_rates`).
    """
    times = np.asarray(times_s, dtype=float)
    rates = key_rates(times, angles_rad, start_rad)
    if slow:
        factor = slowdown(rates, limits, max_acceleration_rad_s2)
        if factor > 1.0:
            # A hair more than needed, so that the times' rounding to 0.1 ms keeps them inside.
            times = times * factor * (1 + 1e-3)
            rates = key_rates(times, angles_rad, start_rad)
    check_rates(source, times, rates, limits, max_acceleration_rad_s2)
    return times


__all__ = ["MAX_ACCELERATION_RAD_S2", "KeyRates", "check_rates", "key_rates", "limit_trajectory", "slowdown"]
