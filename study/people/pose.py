"""Body poses of the people (joint angles, root placement) from the scenario's ground truth.

Everything is vectorised over time and people, so the controller can aim at the people's
heads at its own rate and the renderer can pose them at the video's, from one computation.
Angles of the figure's joints are in radians, in the order of :data:`PERSON_JOINTS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from study.people.track import CROSS_ARMS, POINT, WAVE, PeopleTrack

PERSON_JOINTS = (
    "neck_yaw",
    "neck_pitch",
    "jaw",
    "shoulder_l_abduct",
    "shoulder_l_flex",
    "shoulder_l_twist",
    "elbow_l",
    "shoulder_r_abduct",
    "shoulder_r_flex",
    "shoulder_r_twist",
    "elbow_r",
    "hip_l",
    "knee_l",
    "hip_r",
    "knee_r",
)
"""The joints of person.xml that :func:`pose_people` sets, in column order."""

J = {name: column for column, name in enumerate(PERSON_JOINTS)}

NECK_HEIGHT_M = 1.52
"""Height of the neck joint (person.xml)."""
HEAD_CENTER_M = 0.12
"""The skull's centre above the neck joint (person.xml)."""
SHOULDER = np.array([0.0, 0.215, 1.38])
"""The left shoulder joint in the person's frame (the right one mirrors y)."""
CHEST_HEIGHT_M = 1.3
"""Where a pointing arm aims at the other person."""
ROBOT_HEAD_M = np.array([0.0, 0.0, 0.52])
"""Where people look when they look at the robot: its eyes."""

STRIDE_M = 1.4
"""Distance covered by one gait cycle (two steps)."""
WAVE_HZ = 2.0
TALK_HZ = 3.5

_REST = np.radians([0, 0, 0, 6, 0, 0, -10, -6, 0, 0, -10, 0, 0, 0, 0])
_CROSS = {
    "shoulder_l_abduct": -10.0,
    "shoulder_l_flex": -45.0,
    "shoulder_l_twist": -90.0,
    "elbow_l": -80.0,
    "shoulder_r_abduct": 10.0,
    "shoulder_r_flex": -45.0,
    "shoulder_r_twist": 90.0,
    "elbow_r": -68.0,
}


@dataclass(frozen=True)
class PersonPoses:
    """Poses of every person at every time of a :class:`PeopleTrack`.

    Attributes
    ----------
    root_pos_m : ndarray, shape (T, P, 3)
        Mocap position of each root (floor level).
    root_quat : ndarray, shape (T, P, 4)
        Mocap orientation (w, x, y, z): a turn about z by the heading.
    joints_rad : ndarray, shape (T, P, len(PERSON_JOINTS))
        Joint positions (the jaw's is a slide in metres).
    head_m : ndarray, shape (T, P, 3)
        The centre of each skull, where the robot aims.
    speaking : ndarray of bool, shape (T, P)
        Whether the speech bubble shows.
    """

    root_pos_m: np.ndarray
    root_quat: np.ndarray
    joints_rad: np.ndarray
    head_m: np.ndarray
    speaking: np.ndarray


def _to_local(vectors: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """World vectors (..., 3) into the frame of a person turned by ``heading`` about z."""
    c, s = np.cos(heading), np.sin(heading)
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.stack([c * x + s * y, -s * x + c * y, z], axis=-1)


def head_centers(root_pos: np.ndarray, heading: np.ndarray, neck_yaw: np.ndarray, neck_pitch: np.ndarray) -> np.ndarray:
    """The skull centre for root positions, headings and neck angles (shapes broadcast, result (..., 3))."""
    yaw = heading + neck_yaw
    # R_z(yaw) R_y(pitch) applied to (0, 0, HEAD_CENTER_M).
    offset = np.stack(
        [
            np.cos(yaw) * np.sin(neck_pitch) * HEAD_CENTER_M,
            np.sin(yaw) * np.sin(neck_pitch) * HEAD_CENTER_M,
            np.cos(neck_pitch) * HEAD_CENTER_M,
        ],
        axis=-1,
    )
    neck = root_pos + np.array([0.0, 0.0, NECK_HEIGHT_M])
    return neck + offset


def pose_people(track: PeopleTrack) -> PersonPoses:
    """Joint angles and root placements of every person at every time of ``track``.

    Notes
    -----
    Gestures blend in and out with :attr:`PeopleTrack.gesture`: waving raises the left arm
    sideways and swings the forearm at 2 Hz; pointing aims the straight right arm at the
    other person's chest; crossed arms fold both forearms in front of the chest; walking
    swings the legs and arms with the distance walked. People look at the robot, at the
    person they point at or converse with, or ahead while they walk. Talking opens and
    closes the mouth at 3.5 Hz and shows the speech bubble.
    """
    t = track.time_s[:, None]
    n_t, n_p = track.position_m.shape[:2]
    root = np.concatenate([track.position_m, np.zeros((n_t, n_p, 1))], axis=-1)
    heading = track.heading_rad
    joints = np.broadcast_to(_REST, (n_t, n_p, len(PERSON_JOINTS))).copy()
    partner = np.where(track.partner >= 0, track.partner, 0)
    partner_root = np.take_along_axis(root, partner[..., None].repeat(3, axis=-1), axis=1)

    # Each part sets or blends into the joints the earlier ones set, in this order.
    _walk(joints, track)
    _wave(joints, track, t)
    _cross_arms(joints, track)
    _point(joints, track, root, partner_root)
    _look(joints, track, root, partner_root)
    # Talking: the mouth opens and closes.
    joints[..., J["jaw"]] = np.where(track.talking, -0.012 * (0.5 - 0.5 * np.cos(2 * np.pi * TALK_HZ * t)), 0.0)

    half = heading / 2
    quat = np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], axis=-1)
    head = head_centers(root, heading, joints[..., J["neck_yaw"]], joints[..., J["neck_pitch"]])
    return PersonPoses(root_pos_m=root, root_quat=quat, joints_rad=joints, head_m=head, speaking=track.talking.copy())


def _blend(joints: np.ndarray, track: PeopleTrack, mask: np.ndarray, column: str, target: np.ndarray | float) -> None:
    """Move one joint toward ``target`` where ``mask`` holds, as far as the gesture has progressed, in place."""
    weight = np.where(mask, track.gesture, 0.0)
    joints[..., J[column]] = (1 - weight) * joints[..., J[column]] + weight * target


def _walk(joints: np.ndarray, track: PeopleTrack) -> None:
    """Legs and arms swing with the distance walked, as far as the walking speed, in place."""
    amplitude = np.clip(track.walk_speed_m_s / 1.2, 0, 1)
    phase = 2 * np.pi * track.walked_m / STRIDE_M
    swing = np.radians(28) * amplitude * np.sin(phase)
    joints[..., J["hip_l"]] = -swing
    joints[..., J["hip_r"]] = swing
    joints[..., J["knee_l"]] = np.radians(35) * amplitude * np.clip(np.sin(phase + 0.6), 0, None)
    joints[..., J["knee_r"]] = np.radians(35) * amplitude * np.clip(-np.sin(phase + 0.6), 0, None)
    joints[..., J["shoulder_l_flex"]] += 0.6 * swing
    joints[..., J["shoulder_r_flex"]] -= 0.6 * swing


def _wave(joints: np.ndarray, track: PeopleTrack, t: np.ndarray) -> None:
    """Waving with the left hand (as in the screen animation), in place."""
    waving = track.doing(WAVE)
    _blend(joints, track, waving, "shoulder_l_abduct", np.radians(150.0))
    _blend(joints, track, waving, "shoulder_l_twist", np.radians(90.0))
    _blend(joints, track, waving, "elbow_l", np.radians(-25.0 + 25.0 * np.sin(2 * np.pi * WAVE_HZ * t)))


def _cross_arms(joints: np.ndarray, track: PeopleTrack) -> None:
    """Both forearms folded in front of the chest, in place."""
    crossed = track.doing(CROSS_ARMS)
    for column, angle in _CROSS.items():
        _blend(joints, track, crossed, column, np.radians(angle))


def _point(joints: np.ndarray, track: PeopleTrack, root: np.ndarray, partner_root: np.ndarray) -> None:
    """The straight right arm aimed at the other person's chest (or at ``track.aim_m``), in place."""
    target = partner_root + np.array([0.0, 0.0, CHEST_HEIGHT_M])
    aimed = np.zeros(track.partner.shape, dtype=bool)
    if track.aim_m is not None:
        aimed = np.isfinite(track.aim_m).all(axis=-1)
        target = np.where(aimed[..., None], track.aim_m, target)
    pointing = track.doing(POINT) & ((track.partner >= 0) | aimed)
    shoulder_r = SHOULDER * np.array([1.0, -1.0, 1.0])
    aim = _to_local(target - root, track.heading_rad) - shoulder_r
    aim /= np.maximum(np.linalg.norm(aim, axis=-1, keepdims=True), 1e-9)
    _blend(joints, track, pointing, "shoulder_r_flex", -np.arcsin(np.clip(aim[..., 0], -1, 1)))
    _blend(joints, track, pointing, "shoulder_r_abduct", np.arctan2(aim[..., 1], -aim[..., 2]))
    _blend(joints, track, pointing, "shoulder_r_twist", 0.0)
    _blend(joints, track, pointing, "elbow_r", 0.0)


def _look(joints: np.ndarray, track: PeopleTrack, root: np.ndarray, partner_root: np.ndarray) -> None:
    """Where the head looks: the robot, the partner (as the gesture progresses), or ahead while walking; in place."""
    heading = track.heading_rad
    neck = root + np.array([0.0, 0.0, NECK_HEIGHT_M + HEAD_CENTER_M])
    partner_head = partner_root + np.array([0.0, 0.0, NECK_HEIGHT_M + HEAD_CENTER_M])
    viewer = ROBOT_HEAD_M if track.viewer_m is None else np.asarray(track.viewer_m, dtype=float)
    robot_yaw, robot_pitch = _yaw_pitch(_to_local(viewer - neck, heading))
    partner_yaw, partner_pitch = _yaw_pitch(_to_local(partner_head - neck, heading))
    weight = np.where(track.partner >= 0, track.gesture, 0.0)
    yaw = (1 - weight) * robot_yaw + weight * partner_yaw
    pitch = (1 - weight) * robot_pitch + weight * partner_pitch
    ahead = np.clip(track.turn, 0, 1)
    yaw = (1 - ahead) * yaw
    pitch = (1 - ahead) * pitch + ahead * np.radians(8.0)
    joints[..., J["neck_yaw"]] = np.clip(yaw, np.radians(-75), np.radians(75))
    joints[..., J["neck_pitch"]] = np.clip(pitch, np.radians(-30), np.radians(40))


def _yaw_pitch(local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neck yaw and pitch (positive: down) that look along vectors in the person's frame."""
    return np.arctan2(local[..., 1], local[..., 0]), np.arctan2(-local[..., 2], np.hypot(local[..., 0], local[..., 1]))
