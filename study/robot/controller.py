"""The gaze controller: the model's output -> whom to look at -> HeadYaw and HeadPitch.

Two parts, both pure functions of their inputs:

* :func:`select_targets` turns each predictor step's probabilities into the person looked
  at, with hysteresis (a margin and a minimum hold time) so that the head does not flicker
  between two nearly equally likely people, and the documented handling of the screen
  model's "box" and of absent people;
* :func:`track_head` turns the looked-at points into head angles at the control rate, within
  the joint limits, under a speed limit below the Nao's and an acceleration limit, so that
  turns start and stop smoothly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from study._mujoco import import_mujoco
from study.robot.config import ControllerConfig
from study.robot.scene import HeadLimits, Scene

AHEAD = -1
"""Looked-at code for 'straight ahead' (nobody present, or the box under ``box_target: ahead``)."""


@dataclass(frozen=True)
class HeadGeometry:
    """Where the head turns and where its eye camera sits, from the model.

    Attributes
    ----------
    pivot_m : ndarray, shape (3,)
        World position of the HeadYaw and HeadPitch axes (they intersect on the Nao).
    camera_m : ndarray, shape (3,)
        The eye camera's position in the head frame (ahead of and above the pivot).
    limits : HeadLimits
    """

    pivot_m: np.ndarray
    camera_m: np.ndarray
    limits: HeadLimits

    @classmethod
    def from_scene(cls, scene: Scene) -> HeadGeometry:
        mujoco = import_mujoco()
        m = scene.model
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        pivot = d.xpos[m.body("Head").id].copy()
        if m.cam_bodyid[scene.eyes_camera] != m.body("Head").id:
            raise ValueError("the eyes camera must belong to the Head body")
        return cls(pivot_m=pivot, camera_m=m.cam_pos[scene.eyes_camera].copy(), limits=scene.limits)


def aim_head(geometry: HeadGeometry, points_m: np.ndarray) -> np.ndarray:
    """HeadYaw and HeadPitch that put each point on the eye camera's optical axis.

    Parameters
    ----------
    geometry : HeadGeometry
    points_m : ndarray, shape (..., 3)
        Points to look at, in world coordinates.

    Returns
    -------
    ndarray, shape (..., 2)
        (yaw, pitch) in radians, NOT clipped to the joint limits.

    Notes
    -----
    The camera sits at ``c = (cx, 0, cz)`` in the head frame and looks along its x axis, so the
    yaw is the point's bearing from the pivot, and the pitch ``p`` solves
    ``sin(p) dx + cos(p) dz = cz`` for the point's horizontal distance ``dx`` and height
    ``dz`` above the pivot: ``p = asin(cz / r) - atan2(dz, dx)`` with ``r = hypot(dx, dz)``.
    Positive pitch looks down, as in NAOqi.
    """
    delta = np.asarray(points_m, dtype=float) - geometry.pivot_m
    yaw = np.arctan2(delta[..., 1], delta[..., 0])
    dx = np.hypot(delta[..., 0], delta[..., 1])
    dz = delta[..., 2]
    r = np.maximum(np.hypot(dx, dz), abs(geometry.camera_m[2]) + 1e-6)
    pitch = np.arcsin(geometry.camera_m[2] / r) - np.arctan2(dz, dx)
    return np.stack([yaw, pitch], axis=-1)


def select_targets(
    probabilities: np.ndarray,
    step_s: float,
    slot_person: np.ndarray,
    present: np.ndarray,
    target_names: tuple[str, ...],
    config: ControllerConfig,
) -> np.ndarray:
    """The person the robot looks at after each predictor step.

    Parameters
    ----------
    probabilities : ndarray, shape (S, n_targets)
        The predictor's output per step.
    step_s : float
        Time between steps.
    slot_person : ndarray of int, shape (n_targets,)
        The person (index into the scene's people) in each target slot, -1 for an empty
        slot or the box.
    present : ndarray of bool, shape (S, n_people)
        Whether each person is tracked at each step (only they can be looked at).
    target_names : tuple of str
        The predictor's target names (``"box"`` marks the screen animation's box).
    config : ControllerConfig

    Returns
    -------
    ndarray of int, shape (S,)
        The looked-at person per step, or :data:`AHEAD`.

    Notes
    -----
    A switch from the current person to the most probable one needs both a probability
    lead of ``config.hysteresis`` and ``config.min_hold_s`` on the current target; a
    current person who stops being tracked is replaced at once. The box (screen model):
    ``keep`` holds the current person while the box is the top choice, ``next_best`` drops
    the box and takes the most probable person, ``ahead`` treats it as one more target,
    straight ahead. With nobody tracked the robot looks straight ahead.
    """
    probabilities = np.asarray(probabilities, dtype=float)
    selector = TargetSelector(slot_person, target_names, config)
    looked = np.full(probabilities.shape[0], AHEAD, dtype=int)
    for step in range(probabilities.shape[0]):
        looked[step] = selector.update(probabilities[step], present[step], step_s)
    return looked


class TargetSelector:
    """:func:`select_targets` one predictor step at a time (the live loop's form of it).

    Parameters
    ----------
    slot_person : ndarray of int, shape (n_targets,)
        The person in each target slot, -1 for an empty slot or the box; may change
        between steps (:attr:`slot_person` is read at each update).
    target_names : tuple of str
    config : ControllerConfig
    """

    def __init__(self, slot_person: np.ndarray, target_names: tuple[str, ...], config: ControllerConfig) -> None:
        self.slot_person = np.asarray(slot_person, dtype=int)
        self.config = config
        self.is_box = np.array([name == "box" for name in target_names])
        self.current: int | None = None  # person index or AHEAD
        self.held_s = np.inf

    def update(self, p: np.ndarray, present: np.ndarray, step_s: float) -> int:
        """The looked-at person (or :data:`AHEAD`) after one step's probabilities ``p``."""
        config, is_box = self.config, self.is_box
        # Candidates: each person at the probability of their slot; "ahead" for the box if asked.
        scores: dict[int, float] = {}
        for slot in range(p.shape[0]):
            person = int(self.slot_person[slot])
            if person >= 0 and present[person]:
                scores[person] = scores.get(person, 0.0) + p[slot]
        box_p = float(p[is_box].sum()) if is_box.any() else 0.0
        if config.box_target == "ahead" and is_box.any():
            scores[AHEAD] = box_p
        self.held_s += step_s
        if not scores:
            self.current, self.held_s = None, np.inf
            return AHEAD
        best = max(scores, key=lambda k: (scores[k], -k))
        if self.current is None or self.current not in scores:
            self.current, self.held_s = best, 0.0
        elif best != self.current:
            box_on_top = is_box.any() and box_p > max(scores.values())
            keep_for_box = config.box_target == "keep" and box_on_top
            lead = scores[best] - scores[self.current]
            if not keep_for_box and lead >= config.hysteresis and self.held_s >= config.min_hold_s:
                self.current, self.held_s = best, 0.0
        return self.current


def track_head(
    desired_rad: np.ndarray,
    dt_s: float,
    limits: HeadLimits,
    config: ControllerConfig,
    start_rad: np.ndarray | None = None,
) -> np.ndarray:
    """Head angles that follow the desired angles within the joint, speed and acceleration limits.

    Parameters
    ----------
    desired_rad : ndarray, shape (N, 2)
        Desired (yaw, pitch) per control step; clipped to the joint limits first.
    dt_s : float
        Control period.
    limits : HeadLimits
    config : ControllerConfig
        ``speed_fraction`` of the Nao's joint speeds and ``acceleration_rad_s2``.
    start_rad : ndarray, shape (2,), optional
        Initial angles (default 0, 0: looking straight ahead).

    Returns
    -------
    ndarray, shape (N, 2)
        The head angles after each control step.

    Notes
    -----
    Per joint, the commanded speed is the largest from which the head can still stop exactly
    at the goal, and before a joint limit, while the speed changes by at most ``dv = a dt``
    per step: the largest ``v`` whose braking run ``dt (v + (v - dv) + (v - 2 dv) + ...)``
    (down to the last positive term) fits in the distance left, :func:`_stopping_speed`.
    The speed changes toward that command by at most ``dv`` per step. So speeds never exceed
    ``speed_fraction`` times the Nao's limits, accelerations never exceed
    ``acceleration_rad_s2``, and the head lands on a still target without overshoot.
    """
    desired = np.asarray(desired_rad, dtype=float)
    head = HeadTracker(dt_s, limits, config, start_rad)
    out = np.empty_like(desired)
    for step in range(desired.shape[0]):
        out[step] = head.step(desired[step])
    return out


class HeadTracker:
    """:func:`track_head` one control step at a time (the live loop's form of it).

    Attributes
    ----------
    angle_rad, velocity_rad_s : ndarray, shape (2,)
        The head's (yaw, pitch) and their speeds after the latest step.

    Notes
    -----
    Each step works on the two joints as Python floats (:func:`_stopping_speed_one`): a few
    microseconds where numpy's per-call overhead on two-element arrays costs a hundred, which
    the live loop pays several times a frame. The arithmetic is the same, operation for
    operation, so the angles are those of the array form.
    """

    def __init__(
        self, dt_s: float, limits: HeadLimits, config: ControllerConfig, start_rad: np.ndarray | None = None
    ) -> None:
        self.dt_s, self.limits = float(dt_s), limits
        self._lower = [float(x) for x in limits.lower_rad]
        self._upper = [float(x) for x in limits.upper_rad]
        self._v_max = [float(config.speed_fraction * x) for x in limits.max_velocity_rad_s]
        self._dv = float(config.acceleration_rad_s2 * dt_s)
        start = [0.0, 0.0] if start_rad is None else [float(x) for x in start_rad]
        self._q = [min(max(x, lo), hi) for x, lo, hi in zip(start, self._lower, self._upper, strict=True)]
        self._v = [0.0, 0.0]

    @property
    def angle_rad(self) -> np.ndarray:
        return np.array(self._q)

    @property
    def velocity_rad_s(self) -> np.ndarray:
        return np.array(self._v)

    def step(self, desired_rad: np.ndarray) -> np.ndarray:
        """Advance one control period toward ``desired_rad`` (clipped to the joint limits); the new angles."""
        dv, dt = self._dv, self.dt_s
        for j in range(2):
            q, v, lo, hi, v_max = self._q[j], self._v[j], self._lower[j], self._upper[j], self._v_max[j]
            error = min(max(float(desired_rad[j]), lo), hi) - q
            sign = 1.0 if error > 0 else (-1.0 if error < 0 else 0.0)
            v_goal = sign * min(v_max, _stopping_speed_one(abs(error), dv, dt))
            v = v + min(max(v_goal - v, -dv), dv)
            # Never faster than the head can stop before a joint limit (always reachable within dv).
            v = min(
                max(v, -min(v_max, _stopping_speed_one(q - lo, dv, dt))),
                min(v_max, _stopping_speed_one(hi - q, dv, dt)),
            )
            self._q[j] = min(max(q + v * dt, lo), hi)
            self._v[j] = v
        return np.array(self._q)


def _stopping_speed_one(distance: float, dv: float, dt: float) -> float:
    """:func:`_stopping_speed` for one distance, in floats (the same operations in the same order)."""
    distance = max(distance, 0.0)
    accel = dv / dt
    bound = accel * (math.sqrt(dt**2 / 4 + 2 * distance / accel) - dt / 2)
    n = max(math.ceil(bound / dv - 1e-9), 1.0)
    v = (distance / dt + dv * n * (n - 1) / 2) / n
    if v <= (n - 1) * dv and n > 1:
        fewer = max(n - 1, 1.0)
        return (distance / dt + dv * fewer * (fewer - 1) / 2) / fewer
    return v


def _stopping_speed(distance: np.ndarray, dv: float, dt: float) -> np.ndarray:
    """The largest speed ``v`` whose step-wise braking run ``dt * sum(v - i dv)`` (positive terms) fits in ``distance``.

    With ``n`` positive terms (``(n - 1) dv < v <= n dv``) the run is ``dt (n v - dv n (n - 1) / 2)``;
    ``n`` comes from the continuous bound ``a (sqrt(dt^2 / 4 + 2 d / a) - dt / 2)``, which the
    run meets at every multiple of ``dv`` and exceeds in between.

    Examples
    --------
    >>> float(_stopping_speed(np.array(0.002), dv=0.25, dt=0.01))  # lands in one 0.01 s step
    0.2
    >>> float(_stopping_speed(np.array(0.003), dv=0.25, dt=0.01))  # 0.275 then 0.025 rad/s
    0.275
    """
    distance = np.maximum(np.asarray(distance, dtype=float), 0.0)
    accel = dv / dt
    bound = accel * (np.sqrt(dt**2 / 4 + 2 * distance / accel) - dt / 2)
    n = np.maximum(np.ceil(bound / dv - 1e-9), 1.0)
    v = (distance / dt + dv * n * (n - 1) / 2) / n
    fewer = np.maximum(n - 1, 1.0)
    v_fewer = (distance / dt + dv * fewer * (fewer - 1) / 2) / fewer
    return np.where((v <= (n - 1) * dv) & (n > 1), v_fewer, v)


__all__ = ["AHEAD", "HeadGeometry", "HeadTracker", "TargetSelector", "aim_head", "select_targets", "track_head"]
