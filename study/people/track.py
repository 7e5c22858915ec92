"""The people of a scene on a time grid: where each person is and what they do.

A :class:`PeopleTrack` is what both the robot's evaluation scenario
(:func:`study.robot.scenario.simulate_people`) and the stimuli's schedules
(:func:`study.stimuli.scene.people_track`) produce, and what
:func:`study.people.pose.pose_people` turns into the figures' joint angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STAND, WAVE, POINT, CROSS_ARMS, CONVERSE, ENTER, LEAVE, MOVE = range(8)
"""Action codes of :attr:`PeopleTrack.action` (standing still between events is STAND)."""

ACTION_CODES = {
    "stand": STAND,
    "wave": WAVE,
    "point": POINT,
    "cross_arms": CROSS_ARMS,
    "converse": CONVERSE,
    "enter": ENTER,
    "leave": LEAVE,
    "move": MOVE,
}
ACTION_NAMES = {code: name for name, code in ACTION_CODES.items()}


@dataclass(frozen=True)
class PeopleTrack:
    """The scene's people on a time grid (T times, P people).

    Attributes
    ----------
    time_s : ndarray, shape (T,)
    names : tuple of str
    home_angle_deg : ndarray, shape (P,)
        Each person's home spot angle (used to map people to a layout's slots).
    position_m : ndarray, shape (T, P, 2)
        Floor position (x ahead of the robot, y to its left).
    heading_rad : ndarray, shape (T, P)
        The direction the person's body faces (0: the robot's forward direction).
    in_scene : ndarray of bool, shape (T, P)
        From the start of an entry to the end of an exit (or from time 0 if present at start).
    action : ndarray of int8, shape (T, P)
        The current action code (:data:`STAND`, ...); STAND between events.
    fast : ndarray of bool, shape (T, P)
        Whether the current walk is fast.
    sideways : ndarray of bool, shape (T, P)
        During a move: whether the angle changes (moving left or right) rather than only
        the distance (moving forward or back).
    talking : ndarray of bool, shape (T, P)
    partner : ndarray of int, shape (T, P)
        The index of the person pointed at or conversed with, else -1.
    gesture : ndarray, shape (T, P)
        0-1: how far the current gesture (arms, head turn) has built up.
    turn : ndarray, shape (T, P)
        0-1: how far the body has turned toward its walking direction.
    walk_speed_m_s : ndarray, shape (T, P)
    walked_m : ndarray, shape (T, P)
        Distance walked in the current walk (drives the gait).
    gestures : ndarray of bool, shape (T, P, 8), optional
        Actions done at the same time, by action code (a person of the screen clip may point
        with the right hand while waving with the left); default: ``action`` alone.
    aim_m : ndarray, shape (T, P, 3), optional
        Where a pointing arm aims (the screen clip's box); NaN or absent: the partner's chest.
    viewer_m : ndarray, shape (3,), optional
        The point people look at when they look at the viewer; default: the robot's eyes.
    """

    time_s: np.ndarray
    names: tuple[str, ...]
    home_angle_deg: np.ndarray
    position_m: np.ndarray
    heading_rad: np.ndarray
    in_scene: np.ndarray
    action: np.ndarray
    fast: np.ndarray
    sideways: np.ndarray
    talking: np.ndarray
    partner: np.ndarray
    gesture: np.ndarray
    turn: np.ndarray
    walk_speed_m_s: np.ndarray
    walked_m: np.ndarray
    gestures: np.ndarray | None = None
    aim_m: np.ndarray | None = None
    viewer_m: np.ndarray | None = None

    def doing(self, code: int) -> np.ndarray:
        """Whether each person does action ``code`` at each time, shape (T, P)."""
        if self.gestures is not None:
            return self.gestures[..., code]
        return self.action == code

    @property
    def n_people(self) -> int:
        return len(self.names)

    @property
    def angle_deg(self) -> np.ndarray:
        """Angle of each person from the robot, degrees, positive to the robot's left; shape (T, P)."""
        return np.degrees(np.arctan2(self.position_m[..., 1], self.position_m[..., 0]))

    @property
    def distance_m(self) -> np.ndarray:
        """Floor distance of each person from the robot; shape (T, P)."""
        return np.hypot(self.position_m[..., 0], self.position_m[..., 1])
