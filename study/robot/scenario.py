"""The evaluation scenario as ground truth on a time grid: where each person is and what they do.

:func:`simulate_people` evaluates a :class:`~study.robot.config.ScenarioConfig` at any
times. It is a pure function of the scenario and the times, so the perception (at each
predictor's rate), the gaze controller (at the control rate) and the renderer (at the video
rate) all see one consistent scene.
"""

from __future__ import annotations

import numpy as np

from study.people.track import ACTION_CODES, CROSS_ARMS, STAND, WAVE, PeopleTrack
from study.robot.config import ScenarioConfig, SceneEvent

GESTURE_RAMP_S = 0.4
"""How long an arm gesture or a head turn takes to build up and to release."""

TURN_RAMP_S = 0.4
"""How long a person takes to turn from facing the robot to facing their walking direction."""


def spot(angle_deg: float, distance_m: float) -> np.ndarray:
    """The floor point (x, y) at an angle and distance from the robot.

    Examples
    --------
    >>> spot(90.0, 2.0).round(6).tolist()
    [0.0, 2.0]
    """
    angle = np.radians(angle_deg)
    return np.array([distance_m * np.cos(angle), distance_m * np.sin(angle)])


def _ease(u: np.ndarray) -> np.ndarray:
    """Cycloidal progress 0 -> 1 with zero speed at both ends (a walk starts and stops smoothly)."""
    return u - np.sin(2 * np.pi * u) / (2 * np.pi)


def _ease_rate(u: np.ndarray) -> np.ndarray:
    """Derivative of :func:`_ease`."""
    return 1 - np.cos(2 * np.pi * u)


def _ramp(
    t: np.ndarray, start: float, end: float, ramp: float, hold_start: bool = False, hold_end: bool = False
) -> np.ndarray:
    """1 inside [start, end) with linear ramps of ``ramp`` s at the ends, 0 outside."""
    ramp = max(min(ramp, (end - start) / 2), 1e-6)
    up = np.ones_like(t) if hold_start else np.clip((t - start) / ramp, 0, 1)
    down = np.ones_like(t) if hold_end else np.clip((end - t) / ramp, 0, 1)
    return np.where((t >= start) & (t < end), np.minimum(up, down), 0.0)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _side_sign(side: str | None, y: float) -> float:
    if side is not None:
        return 1.0 if side == "left" else -1.0
    return 1.0 if y > 0 else -1.0


def simulate_people(scenario: ScenarioConfig, time_s: np.ndarray) -> PeopleTrack:
    """Evaluate the scenario at the given times.

    Parameters
    ----------
    scenario : ScenarioConfig
    time_s : ndarray, shape (T,)
        Times in seconds (any order; usually a regular grid from 0).

    Returns
    -------
    PeopleTrack

    Notes
    -----
    A person who enters walks in a straight line from the wings (``scenario.wings_m`` to the
    robot's left or right, level with their destination) to their spot; one who leaves walks
    from their spot straight out to the wings. Walks follow a cycloidal speed profile (zero
    speed at both ends). Before their first entry and after their exit a person waits in the
    wings, outside the tracking zone.

    Examples
    --------
    >>> from study.robot.config import ScenarioConfig
    >>> scenario = ScenarioConfig.model_validate({"people": [{"name": "a", "angle_deg": 0,
    ...     "distance_m": 2, "events": [{"start_s": 1, "action": "enter"}]}]})
    >>> track = simulate_people(scenario, np.array([0.0, 2.5, 5.0]))
    >>> track.in_scene[:, 0].tolist(), track.position_m[-1, 0].round(3).tolist()
    ([False, True, True], [2.0, 0.0])
    """
    t = np.asarray(time_s, dtype=float)
    n_t, n_p = t.size, len(scenario.people)
    names = tuple(person.name for person in scenario.people)
    index = {name: k for k, name in enumerate(names)}
    track = {
        "position_m": np.zeros((n_t, n_p, 2)),
        "heading_rad": np.zeros((n_t, n_p)),
        "in_scene": np.zeros((n_t, n_p), dtype=bool),
        "action": np.full((n_t, n_p), STAND, dtype=np.int8),
        "fast": np.zeros((n_t, n_p), dtype=bool),
        "sideways": np.zeros((n_t, n_p), dtype=bool),
        "talking": np.zeros((n_t, n_p), dtype=bool),
        "partner": np.full((n_t, n_p), -1, dtype=np.int64),
        "gesture": np.zeros((n_t, n_p)),
        "turn": np.zeros((n_t, n_p)),
        "walk_speed_m_s": np.zeros((n_t, n_p)),
        "walked_m": np.zeros((n_t, n_p)),
    }
    home_angle = np.array([person.angle_deg for person in scenario.people], dtype=float)
    for k, person in enumerate(scenario.people):
        _simulate_person(person, k, t, index, scenario.wings_m, track)
    # Standing people face the robot; walking people turn toward where they go.
    position = track["position_m"]
    facing_robot = np.arctan2(-position[..., 1], -position[..., 0])
    walk_heading = track.pop("_walk_heading")
    heading = facing_robot + track["turn"] * _wrap(walk_heading - facing_robot)
    track["heading_rad"] = _wrap(heading)
    return PeopleTrack(time_s=t, names=names, home_angle_deg=home_angle, **track)


def _simulate_person(person, k: int, t: np.ndarray, index: dict[str, int], wings_m: float, track: dict) -> None:
    """Fill person ``k``'s columns of ``track`` from their events, in order (later events overwrite)."""
    events: list[SceneEvent] = list(person.events)
    home = spot(person.angle_deg, person.distance_m)
    walk_heading = track.setdefault("_walk_heading", np.zeros_like(track["heading_rad"]))
    # Where the person is before anything happens: at home, or in the wings of their first entry.
    first_enter = next((e for e in events if e.action == "enter"), None)
    if person.present_at_start or first_enter is None:
        position = home
        track["in_scene"][:, k] = person.present_at_start
    else:
        destination = _destination(first_enter, home, home)
        position = np.array([destination[0], _side_sign(first_enter.side, destination[1]) * wings_m])
        walk_heading[:, k] = np.arctan2(destination[1] - position[1], destination[0] - position[0])
        track["turn"][:, k] = 1.0
    track["position_m"][:, k] = position

    for event in events:
        start, end = event.start_s, event.end_s
        after = t >= start
        during = after & (t < end)
        code = ACTION_CODES[event.action]
        track["action"][during, k] = code
        track["talking"][during, k] = event.talking
        if event.at is not None:
            track["partner"][during, k] = index[event.at]
            track["gesture"][:, k] = np.maximum(track["gesture"][:, k], _ramp(t, start, end, GESTURE_RAMP_S))
        elif code in (WAVE, CROSS_ARMS):
            track["gesture"][:, k] = np.maximum(track["gesture"][:, k], _ramp(t, start, end, GESTURE_RAMP_S))
        if not event.walks:
            continue
        if event.action == "enter":
            destination = _destination(event, home, home)
            origin = np.array([destination[0], _side_sign(event.side, destination[1]) * wings_m])
            track["in_scene"][after, k] = True
        elif event.action == "leave":
            origin = position
            destination = np.array([position[0], _side_sign(event.side, position[1]) * wings_m])
            track["in_scene"][t >= end, k] = False
        else:
            origin = position
            destination = _destination(event, home, position)
            moved = np.degrees(abs(np.arctan2(destination[1], destination[0]) - np.arctan2(origin[1], origin[0])))
            track["sideways"][during, k] = moved > 1.0
        track["fast"][during, k] = event.speed == "fast"
        u = np.clip((t[during] - start) / (end - start), 0, 1)
        step = destination - origin
        length = float(np.hypot(*step))
        track["position_m"][during, k] = origin + _ease(u)[:, None] * step
        track["position_m"][t >= end, k] = destination
        track["walk_speed_m_s"][during, k] = length / (end - start) * _ease_rate(u)
        track["walked_m"][during, k] = length * _ease(u)
        direction = np.arctan2(step[1], step[0]) if length > 1e-9 else 0.0
        walk_heading[after, k] = direction
        turn = _ramp(t, start, end, TURN_RAMP_S, hold_start=event.action == "enter", hold_end=event.action == "leave")
        track["turn"][after, k] = 0.0
        track["turn"][:, k] = np.where(during, turn, track["turn"][:, k])
        if event.action == "leave":
            track["turn"][t >= end, k] = 1.0
        position = destination


def _destination(event: SceneEvent, home: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Where an enter or move event ends: the given angle/distance, defaults from ``home`` or ``current``."""
    base = home if event.action == "enter" else current
    angle = event.angle_deg if event.angle_deg is not None else float(np.degrees(np.arctan2(base[1], base[0])))
    distance = event.distance_m if event.distance_m is not None else float(np.hypot(*base))
    return spot(angle, distance)
