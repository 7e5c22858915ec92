"""The simulated Kinect 2: the scene's people -> each experiment's feature matrix per frame.

The layouts are exactly those of :mod:`study.schedule.model`: screen, 4 slots x
:data:`~study.schedule.SCREEN_FEATURES`; VR, 3 slots x :data:`~study.schedule.VR_FEATURES`;
angles in degrees relative to the robot's torso (positive to its left), distances in metres.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from study.people.track import CONVERSE, CROSS_ARMS, ENTER, LEAVE, MOVE, POINT, WAVE, PeopleTrack
from study.robot.config import NoiseConfig, PerceptionConfig
from study.schedule import SCREEN_FEATURES, VR_FEATURES

LAYOUT_FEATURES = {"screen": SCREEN_FEATURES, "vr": VR_FEATURES}

GESTURE_SEEN = 0.5
"""A gesture is detected once the arm is half way into it (the skeleton shows it)."""


def assign_slots(home_angle_deg: np.ndarray, slot_angles_deg: list[float] | np.ndarray) -> np.ndarray:
    """Map each person to one slot of a layout for the whole video.

    Parameters
    ----------
    home_angle_deg : ndarray, shape (P,)
        Each person's home angle.
    slot_angles_deg : sequence of float, length S >= P
        The layout's slot angles.

    Returns
    -------
    ndarray of int, shape (P,)
        The slot of each person: the assignment with the smallest total angle difference
        (scipy's linear_sum_assignment), so people keep their left-to-right order.

    Examples
    --------
    >>> assign_slots(np.array([40.0, -35.0, 0.0]), [-45.0, 0.0, 45.0]).tolist()
    [2, 0, 1]
    >>> assign_slots(np.array([40.0, -35.0, 0.0]), [-60.0, -30.0, 30.0, 60.0]).tolist()
    [3, 1, 2]
    """
    slots = np.asarray(slot_angles_deg, dtype=float)
    homes = np.asarray(home_angle_deg, dtype=float)
    if homes.size > slots.size:
        raise ValueError(f"{homes.size} people but the layout has only {slots.size} slots")
    cost = np.abs(homes[:, None] - slots[None, :])
    people, chosen = linear_sum_assignment(cost)
    result = np.empty(homes.size, dtype=int)
    result[people] = chosen
    return result


def tracked(track: PeopleTrack, config: PerceptionConfig) -> np.ndarray:
    """Whether each person is seen at each time: in the scene and inside the tracking zone; shape (T, P)."""
    inside = (track.distance_m <= config.tracking_range_m) & (np.abs(track.angle_deg) <= config.tracking_half_angle_deg)
    return track.in_scene & inside


def vr_characteristic(track: PeopleTrack) -> np.ndarray:
    """The VR layout's characteristic code per time and person (1-8, section 3.1.3.2)."""
    code = np.ones(track.action.shape, dtype=np.float32)
    action = track.action
    code[action == MOVE] = np.where(track.sideways[action == MOVE], 2, 3)
    code[action == WAVE] = 4
    code[action == CROSS_ARMS] = 5
    code[action == CONVERSE] = 6
    code[(action == ENTER) | (action == LEAVE)] = 7
    code[action == POINT] = 8
    # A gesture that has not yet built up still reads as standing.
    building = np.isin(action, (WAVE, CROSS_ARMS, POINT)) & (track.gesture < GESTURE_SEEN)
    code[building] = 1
    return code


def screen_movement(track: PeopleTrack) -> np.ndarray:
    """The screen layout's movement code: 0 standing, 1/2 entering slow/fast, 3/4 leaving slow/fast."""
    movement = np.zeros(track.action.shape, dtype=np.float32)
    movement[track.action == ENTER] = 1
    movement[track.action == LEAVE] = 3
    movement[np.isin(track.action, (ENTER, LEAVE)) & track.fast] += 1
    return movement


def perceive(
    track: PeopleTrack,
    experiment: str,
    config: PerceptionConfig,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The feature matrix of one experiment's layout at every time of ``track``.

    Parameters
    ----------
    track : PeopleTrack
        The scene at the predictor's frame times.
    experiment : {"screen", "vr"}
    config : PerceptionConfig
    rng : numpy.random.Generator, optional
        Needed when ``config.noise`` is non-zero.

    Returns
    -------
    features : ndarray of float32, shape (T, n_slots, n_features)
        Feature order as in :data:`study.schedule.SCREEN_FEATURES` / :data:`VR_FEATURES`. An
        untracked person (or an empty slot) has all features 0 except the slot's angle.
    slot_of_person : ndarray of int, shape (P,)
        Which slot each person fills (:func:`assign_slots`).

    Notes
    -----
    presence: tracked (in the scene and within ``tracking_range_m`` and
    ``tracking_half_angle_deg``); distance and angle: the person's floor position
    relative to the robot's torso; waving, pointing, crossed arms: once the gesture is half
    built up; talking: while the person speaks (Kinect's microphone array); screen movement:
    entering or leaving, slow or fast; VR pointed_at_by: how many tracked people point at
    the person.
    """
    names = LAYOUT_FEATURES[experiment]
    slot_angles = np.asarray(getattr(config.slot_angles_deg, experiment), dtype=np.float32)
    slot_of_person = assign_slots(track.home_angle_deg, slot_angles)
    seen = tracked(track, config)
    angle = track.angle_deg.astype(np.float32)
    distance = track.distance_m.astype(np.float32)
    talking = track.talking.astype(np.float32)
    waving = ((track.action == WAVE) & (track.gesture >= GESTURE_SEEN)).astype(np.float32)
    pointing = ((track.action == POINT) & (track.gesture >= GESTURE_SEEN)).astype(np.float32)
    noise = config.noise
    if _noisy(noise):
        if rng is None:
            raise ValueError("perception noise needs a random generator")
        angle = angle + rng.normal(0.0, noise.angle_deg, angle.shape).astype(np.float32)
        distance = np.maximum(distance + rng.normal(0.0, noise.distance_m, distance.shape).astype(np.float32), 0.0)
        talking, waving, pointing = (_flip(flag, noise.flag_flip, rng) for flag in (talking, waving, pointing))

    columns: dict[str, np.ndarray] = {
        "presence": np.ones_like(angle),
        "distance_m": distance,
        "angle_deg": angle,
        "talking": talking,
        "waving": waving,
        "pointing": pointing,
        "movement": screen_movement(track),
        "characteristic": vr_characteristic(track),
    }
    if "pointed_at_by" in names:
        pointer = (track.action == POINT) & (track.gesture >= GESTURE_SEEN) & seen
        counts = np.zeros(angle.shape, dtype=np.float32)
        for k in range(track.n_people):
            counts += pointer[:, [k]] & (track.partner[:, [k]] == np.arange(track.n_people)[None, :])
        columns["pointed_at_by"] = counts

    return fill_slots(columns, seen, slot_of_person, slot_angles, experiment), slot_of_person


def fill_slots(
    columns: dict[str, np.ndarray],
    seen: np.ndarray,
    slot_of_person: np.ndarray,
    slot_angles_deg: np.ndarray,
    experiment: str,
) -> np.ndarray:
    """Place each person's features in their slot of the layout: the feature matrices.

    Parameters
    ----------
    columns : dict of str to ndarray, shape (T, P)
        Each feature of :data:`LAYOUT_FEATURES` ``[experiment]`` per time and person.
    seen : ndarray of bool, shape (T, P)
        Whether each person is tracked; an unseen person leaves their slot absent.
    slot_of_person : ndarray of int, shape (P,)
    slot_angles_deg : ndarray, shape (S,)
    experiment : {"screen", "vr"}

    Returns
    -------
    ndarray of float32, shape (T, S, n_features)
        Absent slots are all 0 except the slot's angle, as in the schedules.
    """
    names = LAYOUT_FEATURES[experiment]
    slot_angles = np.asarray(slot_angles_deg, dtype=np.float32)
    features = np.zeros((seen.shape[0], slot_angles.size, len(names)), dtype=np.float32)
    features[:, :, names.index("angle_deg")] = slot_angles
    slots = np.asarray(slot_of_person, dtype=int)
    if slots.size:
        values = np.stack([np.asarray(columns[name], dtype=np.float32) for name in names], axis=-1)
        # One assignment for all people (their slots are distinct): the live loop calls this every frame.
        features[:, slots] = np.where(np.asarray(seen, dtype=bool)[..., None], values, features[:, slots])
    return features


def _noisy(noise: NoiseConfig) -> bool:
    return noise.angle_deg > 0 or noise.distance_m > 0 or noise.flag_flip > 0


def _flip(flag: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    if rate <= 0:
        return flag
    flips = rng.random(flag.shape) < rate
    return np.where(flips, 1.0 - flag, flag).astype(np.float32)


__all__ = [
    "LAYOUT_FEATURES",
    "assign_slots",
    "fill_slots",
    "perceive",
    "screen_movement",
    "tracked",
    "vr_characteristic",
]
