"""The robot's own awareness as a baseline: a stimulus-driven tracker modelled on NAOqi's ALBasicAwareness.

The question an HRI reviewer asks first is whether a trained gaze model does better than the
head tracking the Nao already has. This module gives that tracking as a third condition of the
robot stage (``robot.conditions: [screen, vr, awareness]``): it chooses whom to look at from the
stimuli the people produce, and the stage's gaze controller turns the choice into head angles,
exactly as for the trained predictors.

What it copies of ALBasicAwareness (NAOqi 2.x documentation, "ALBasicAwareness", sections
*How it works*, *Types of stimulus* and *Engagement Modes*):

* The robot does not look for stimuli; when it gets one, it looks at the stimulus's origin, and
  since a person is there, it engages (tracks) that person.
* The stimulus types People (a person is detected), Sound (any perceived sound) and Movement (any
  perceived movement), with NAOqi's priorities when several come at once: People 1, Sound 4,
  Movement 5 (Touch 2 and TabletTouch 3 have no counterpart in the scene).
* The three engagement modes. ``Unengaged`` (NAOqi's default): any stimulus distracts the robot,
  and it engages the person who produced it. ``FullyEngaged``: once engaged it ignores stimuli
  until it loses the person. ``SemiEngaged`` (the default here, as the issue asks): it keeps
  listening, looks at the origin of a new stimulus, and goes back to the person it is engaged
  with after ``look_stimulus_s``; when it loses that person it listens again and may engage
  someone else.
* A lost person without a new stimulus: the head returns to its standard position (straight
  ahead), unless a person stands in view of the robot's camera, whom ALPeoplePerception would
  report (a People stimulus).

What it cannot copy:

* The stimuli come from the simulated Kinect's people (the robot stage's perception, the same
  sensor the trained models see), not from the Nao's cameras, microphones and their detectors:
  no false or missed detections, no sound localisation error, no reflections; every stimulus
  has a person at its origin, so "checking if there is a human there" always succeeds.
* A stimulus is the onset of an action: someone becoming tracked (entering) is People; starting
  to talk is Sound; starting to walk (enter, move, leave) or to gesture (wave, point, cross
  arms) is Movement. NAOqi's detectors have their own thresholds and delays, which are not
  documented and not modelled.
* NAOqi's tracking modes other than ``Head`` (BodyRotation, WholeBody, MoveContextually), its
  engagement zones and its exact timings are not modelled; the head moves under the robot
  stage's controller, not NAOqi's.

:func:`awareness_targets` is a pure function of the scene's ground truth on the step grid.
"""

from __future__ import annotations

import numpy as np

from study.people.track import CROSS_ARMS, ENTER, LEAVE, MOVE, POINT, WAVE, PeopleTrack
from study.robot.config import AwarenessConfig, PerceptionConfig
from study.robot.controller import AHEAD
from study.robot.perception import GESTURE_SEEN, tracked

PRIORITY = {"people": 1, "sound": 4, "movement": 5}
"""NAOqi's stimulus priorities (lower prevails), for the types the scene produces."""

STIMULI = tuple(PRIORITY)
"""The stimulus columns of :func:`stimuli`, in order."""


def stimuli(track: PeopleTrack, perception: PerceptionConfig) -> np.ndarray:
    """Which stimulus each person produces at each time.

    Parameters
    ----------
    track : PeopleTrack
        The scene on the step grid.
    perception : PerceptionConfig
        Who is tracked (only tracked people produce stimuli).

    Returns
    -------
    ndarray of bool, shape (T, P, 3)
        Per time and person: a People, Sound and Movement stimulus (:data:`STIMULI`), each the
        onset of its cue: becoming tracked, starting to talk, starting to walk or to gesture.
    """
    seen = tracked(track, perception)
    action = track.action
    walking = np.isin(action, (ENTER, LEAVE, MOVE))
    gesturing = np.isin(action, (WAVE, POINT, CROSS_ARMS)) & (track.gesture >= GESTURE_SEEN)
    cues = np.stack([seen, track.talking & seen, (walking | gesturing) & seen], axis=-1)
    before = np.zeros_like(cues)
    before[1:] = cues[:-1]
    # A new movement straight after another (a walk, then a wave) is a new stimulus too.
    new_action = np.zeros(action.shape, dtype=bool)
    new_action[1:] = action[1:] != action[:-1]
    onsets = cues & ~before
    onsets[..., 2] |= cues[..., 2] & new_action
    return onsets


def awareness_targets(
    track: PeopleTrack,
    step_s: float,
    perception: PerceptionConfig,
    config: AwarenessConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Whom the awareness baseline looks at after each step.

    Parameters
    ----------
    track : PeopleTrack
        The scene on a regular step grid (``step_s`` apart).
    step_s : float
    perception : PerceptionConfig
    config : AwarenessConfig
        The engagement mode, the stimulus types and the timings.

    Returns
    -------
    looked : ndarray of int, shape (T,)
        The person looked at, or :data:`~study.robot.controller.AHEAD`.
    engaged : ndarray of int, shape (T,)
        The engaged person (-1: nobody), who differs from ``looked`` while the robot looks
        at a stimulus in SemiEngaged mode.

    Notes
    -----
    Among the stimuli of one step the highest priority prevails, then the nearest person (the
    one ALPeoplePerception would see first). A glance (SemiEngaged) lasts ``look_stimulus_s``
    or until its person is no longer tracked; if the engaged person is lost during it, the
    robot engages the person it is looking at.
    """
    seen = tracked(track, perception)
    onsets = stimuli(track, perception)
    enabled = np.array([kind in config.stimuli for kind in STIMULI])
    priority = np.array([PRIORITY[kind] for kind in STIMULI])
    angle = track.angle_deg
    distance = track.distance_m
    n_t = seen.shape[0]
    looked = np.full(n_t, AHEAD, dtype=int)
    engaged_out = np.full(n_t, -1, dtype=int)
    engaged, glance, glance_left = -1, -1, 0.0
    for step in range(n_t):
        if engaged >= 0 and not seen[step, engaged]:
            # Lost: the person being looked at (a glance) becomes the engaged one, else nobody.
            engaged = glance if glance >= 0 and seen[step, glance] else -1
            glance = -1
        if glance >= 0 and (glance_left <= 1e-9 or not seen[step, glance]):
            glance = -1
        source = _strongest(onsets[step] & enabled, priority, distance[step])
        if source >= 0 and (engaged < 0 or config.engagement_mode != "FullyEngaged"):
            if engaged < 0 or config.engagement_mode == "Unengaged" or source == engaged:
                # A stimulus of the engaged person ends a glance: the head is back on them.
                engaged, glance = source, -1
            else:
                glance, glance_left = source, config.look_stimulus_s
        if engaged < 0:
            # The head was on someone still seen, or it returns to its standard position (ahead).
            previous = looked[step - 1] if step else AHEAD
            if previous != AHEAD and not seen[step, previous]:
                previous = AHEAD
            engaged = _in_view(seen[step], angle[step], distance[step], previous, config)
        if glance >= 0:
            looked[step] = glance
            glance_left -= step_s
        else:
            looked[step] = engaged if engaged >= 0 else AHEAD
        engaged_out[step] = engaged
    return looked, engaged_out


def _strongest(onsets: np.ndarray, priority: np.ndarray, distance: np.ndarray) -> int:
    """The person whose stimulus prevails (highest priority, then nearest), or -1 for none; onsets (P, 3)."""
    people, kinds = np.nonzero(onsets)
    if people.size == 0:
        return -1
    best = min(zip(priority[kinds], distance[people], people, strict=True))
    return int(best[2])


def _in_view(seen: np.ndarray, angle: np.ndarray, distance: np.ndarray, looked: int, config: AwarenessConfig) -> int:
    """A tracked person within the camera's field of view around the current gaze (nearest first), or -1."""
    gaze = 0.0 if looked == AHEAD else float(angle[looked])
    visible = seen & (np.abs(angle - gaze) <= config.camera_half_angle_deg)
    if not visible.any():
        return -1
    candidates = np.flatnonzero(visible)
    return int(candidates[np.argmin(distance[candidates])])


__all__ = ["PRIORITY", "STIMULI", "awareness_targets", "stimuli"]
