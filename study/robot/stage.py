"""The robot stage: one evaluation video per condition, blinded, with NAOqi trajectories.

For each condition (the screen-trained and the VR-trained predictor) the same scenario is
perceived in that predictor's layout, the predictor picks a target every frame, the gaze
controller turns the head, and the scene is rendered to an MP4 whose name does not tell
the condition. The ``awareness`` condition (the baseline, :mod:`study.robot.awareness`) picks
its targets from the people's stimuli instead, and the same controller turns the head.
Outputs (under the stage folder; the names and paths are those of :mod:`study.robot.files`):

``videos/video_<token>.mp4``
    One video per condition; the token comes from the stage seed.
``blinding.json``
    ``{"video_<token>.mp4": "<condition>", ...}``: the only place that names the condition.
``trajectories/<condition>.json``
    The head trajectory for ``ALMotion.angleInterpolation`` (one key per video frame).
``targets/<condition>.csv``
    Per video frame: the predictor's step, its top target (the model's slot label, e.g.
    ``person_1``, and the scene person standing in that slot), its probabilities, the
    person looked at after hysteresis, and the head angles.
``perception/<condition>.npy``
    The feature matrices fed to the predictor (steps x slots x features, float32); for
    ``awareness``, the stimuli per step and person (people, sound, movement; 0 or 1).
``scene.csv``
    Ground truth per video frame and person: in scene, tracked, angle, distance, action,
    talking, partner.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd

from study._mujoco import backend_in_use
from study.context import StageContext
from study.errors import DataError
from study.people.pose import PersonPoses, pose_people
from study.people.track import ACTION_NAMES, PeopleTrack
from study.progress import Progress
from study.robot.awareness import awareness_targets, stimuli
from study.robot.config import PerceptionConfig, RobotConfig
from study.robot.controller import AHEAD, HeadGeometry, aim_head, select_targets, track_head
from study.robot.files import (
    FOLDERS,
    SCENE_CSV,
    perception_file,
    targets_file,
    trajectory_file,
    video_file,
    write_blinding,
)
from study.robot.naoqi import angle_interpolation, write_trajectory
from study.robot.perception import LAYOUT_FEATURES, perceive, tracked
from study.robot.render import FrameRenderer, VideoWriter
from study.robot.scenario import simulate_people
from study.robot.scene import COLOUR_NAMES, SHIRT_RGB, Scene
from study.seeds import make_rng
from study.train.files import load_predictor, predictor_file

log = logging.getLogger("study")

CONDITION_ORDER = ("screen", "vr")
"""The trained predictors' conditions, in the order the stage films them by default."""

OFFSTAGE_M = (0.0, 0.0, -10.0)
"""Where the renderer puts a person who is not in the scene: under the floor, out of every camera's sight."""

AWARENESS = "awareness"
"""The baseline condition: the robot's own awareness, which needs no predictor."""


class Predictor(Protocol):
    """What the stage needs of :class:`study.train.GazePredictor`."""

    experiment: str
    window: int
    target_names: tuple[str, ...]
    feature_names: tuple[str, ...]
    n_persons: int

    def reset(self) -> None: ...

    def step(self, frame_features: np.ndarray) -> tuple[int, np.ndarray]: ...


@dataclass(frozen=True)
class GazeRun:
    """One condition's gaze behaviour on the scenario.

    Attributes
    ----------
    step_time_s : ndarray, shape (S,)
        Predictor step times.
    features : ndarray, shape (S, n_slots, n_features)
    probabilities : ndarray, shape (S, n_targets)
    predicted : ndarray of int, shape (S,)
        The predictor's own target index per step.
    looked : ndarray of int, shape (S,)
        The person looked at after hysteresis, or AHEAD.
    control_time_s : ndarray, shape (C,)
    head_rad : ndarray, shape (C, 2)
        HeadYaw and HeadPitch at the control rate.
    target_names : tuple of str
    slot_person : ndarray of int, shape (n_targets,)
        The scene person in each of the predictor's target slots (-1: empty slot or the box).
    """

    step_time_s: np.ndarray
    features: np.ndarray
    probabilities: np.ndarray
    predicted: np.ndarray
    looked: np.ndarray
    control_time_s: np.ndarray
    head_rad: np.ndarray
    target_names: tuple[str, ...]
    slot_person: np.ndarray

    def head_at(self, time_s: np.ndarray) -> np.ndarray:
        """Head angles at arbitrary times (linear interpolation of the control samples)."""
        return np.stack([np.interp(time_s, self.control_time_s, self.head_rad[:, j]) for j in range(2)], axis=-1)

    def step_at(self, time_s: np.ndarray) -> np.ndarray:
        """The index of the latest predictor step at or before each time."""
        return np.clip(np.searchsorted(self.step_time_s, time_s + 1e-9, side="right") - 1, 0, self.step_time_s.size - 1)


def time_grid(duration_s: float, rate_hz: float) -> np.ndarray:
    """Sample times 0, 1/rate, ... up to and including ``duration_s`` (within rounding)."""
    return np.arange(int(math.floor(duration_s * rate_hz + 1e-9)) + 1) / rate_hz


def drive_gaze(
    predictor: Predictor,
    experiment: str,
    config: RobotConfig,
    geometry: HeadGeometry,
    rng: np.random.Generator | None = None,
) -> GazeRun:
    """Run the perception, the predictor and the controller of one condition over the scenario.

    Parameters
    ----------
    predictor : Predictor
        Fed one frame's feature matrix per step, at ``config.perception.rate_hz.<experiment>``.
    experiment : {"screen", "vr"}
        The layout the predictor was trained on.
    config : RobotConfig
    geometry : HeadGeometry
    rng : numpy.random.Generator, optional
        For perception noise.

    Returns
    -------
    GazeRun
    """
    scenario = config.scenario
    rate = getattr(config.perception.rate_hz, experiment)
    step_times = time_grid(config.duration_s, rate)
    step_track = simulate_people(scenario, step_times)
    features, slot_of_person = perceive(step_track, experiment, config.perception, rng)
    predicted, probabilities = predict_steps(predictor, features)
    slot_person = people_in_slots(slot_of_person, tuple(predictor.target_names))
    present = tracked(step_track, config.perception)
    looked = select_targets(
        probabilities, 1.0 / rate, slot_person, present, tuple(predictor.target_names), config.controller
    )

    control_times = time_grid(config.duration_s, config.controller.control_hz)
    control_poses = pose_people(simulate_people(scenario, control_times))
    step_of_control = np.clip(
        np.searchsorted(step_times, control_times + 1e-9, side="right") - 1, 0, step_times.size - 1
    )
    desired = desired_head(control_poses, looked[step_of_control], geometry)
    head = track_head(desired, 1.0 / config.controller.control_hz, geometry.limits, config.controller)
    return GazeRun(
        step_times,
        features,
        probabilities,
        predicted,
        looked,
        control_times,
        head,
        tuple(predictor.target_names),
        slot_person,
    )


def drive_awareness(config: RobotConfig, geometry: HeadGeometry) -> GazeRun:
    """Run the awareness baseline and the controller over the scenario.

    The baseline's targets (:func:`study.robot.awareness.awareness_targets`) take the place of
    a predictor's: one target slot per scene person plus ``ahead``; its "probabilities" are 1 for
    the person looked at; its "features" are the stimuli per step and person.

    Returns
    -------
    GazeRun
    """
    scenario = config.scenario
    rate = config.awareness.rate_hz
    step_times = time_grid(config.duration_s, rate)
    step_track = simulate_people(scenario, step_times)
    looked, _ = awareness_targets(step_track, 1.0 / rate, config.perception, config.awareness)
    n_people = len(scenario.people)
    slots = np.where(looked == AHEAD, n_people, looked)
    probabilities = np.zeros((step_times.size, n_people + 1))
    probabilities[np.arange(step_times.size), slots] = 1.0
    features = stimuli(step_track, config.perception).astype(np.float32)
    control_times = time_grid(config.duration_s, config.controller.control_hz)
    control_poses = pose_people(simulate_people(scenario, control_times))
    step_of_control = np.clip(
        np.searchsorted(step_times, control_times + 1e-9, side="right") - 1, 0, step_times.size - 1
    )
    desired = desired_head(control_poses, looked[step_of_control], geometry)
    head = track_head(desired, 1.0 / config.controller.control_hz, geometry.limits, config.controller)
    names = (*(person.name for person in scenario.people), "ahead")
    slot_person = np.append(np.arange(n_people), -1)
    return GazeRun(step_times, features, probabilities, slots, looked, control_times, head, names, slot_person)


def predict_steps(predictor: Predictor, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feed the predictor one frame's features per step, from a reset state.

    Returns
    -------
    predicted : ndarray of int, shape (S,)
        The predictor's target index per step.
    probabilities : ndarray, shape (S, n_targets)
    """
    predictor.reset()
    n_steps, n_targets = features.shape[0], len(predictor.target_names)
    probabilities = np.empty((n_steps, n_targets))
    predicted = np.empty(n_steps, dtype=int)
    for step in range(n_steps):
        index, p = predictor.step(features[step])
        predicted[step] = int(index)
        probabilities[step] = np.asarray(p, dtype=float).reshape(n_targets)
    return predicted, probabilities


def people_in_slots(slot_of_person: np.ndarray, target_names: tuple[str, ...]) -> np.ndarray:
    """The scene person in each of the predictor's target slots (-1: nobody there, or the box)."""
    slot_person = np.full(len(target_names), -1, dtype=int)
    for person, slot in enumerate(slot_of_person):
        if slot < len(target_names) and target_names[slot] != "box":
            slot_person[slot] = person
    return slot_person


def desired_head(poses: PersonPoses, looked: np.ndarray, geometry: HeadGeometry) -> np.ndarray:
    """Desired (yaw, pitch) per time: aimed at the looked-at person's head, (0, 0) for AHEAD."""
    n_t = looked.size
    desired = np.zeros((n_t, 2))
    rows = looked != AHEAD
    if rows.any():
        heads = poses.head_m[np.flatnonzero(rows), looked[rows]]
        desired[rows] = aim_head(geometry, heads)
    return desired


def blinded_names(seed: int, conditions: list[str]) -> dict[str, str]:
    """A file name per condition, ``video_<8 hex digits>.mp4``, from the stage seed (distinct)."""
    names: dict[str, str] = {}
    for condition in conditions:
        attempt = 0
        while True:
            token = make_rng(seed, "blinding", condition, attempt).bytes(4).hex()
            name = f"video_{token}.mp4"
            if name not in names.values():
                break
            attempt += 1
        names[condition] = name
    return names


def person_label(config: RobotConfig, person: int) -> str:
    """``person_b (green)``: the name, with the shirt colour when it is a default one."""
    script = config.scenario.people[person]
    rgb = script.shirt_rgb if script.shirt_rgb is not None else SHIRT_RGB[person % len(SHIRT_RGB)]
    colour = COLOUR_NAMES.get(tuple(rgb))
    return f"{script.name} ({colour})" if colour else script.name


def _conditions(config: RobotConfig, train: Path) -> list[str]:
    """The conditions to render: those configured (each predictor's must be exported), else every exported one."""
    if config.conditions is not None:
        for condition in config.conditions:
            if condition == AWARENESS:
                continue
            path = predictor_file(train, condition)
            if not path.is_file():
                raise DataError(f"{path}: no exported predictor for condition {condition}")
        return list(config.conditions)
    found = [c for c in CONDITION_ORDER if predictor_file(train, c).is_file()]
    if not found:
        folder = predictor_file(train, CONDITION_ORDER[0]).parent
        expected = " and/or ".join(predictor_file(train, c).name for c in CONDITION_ORDER)
        raise DataError(f"{folder}: no exported predictor (expected {expected})")
    return found


def _check_predictor(predictor: Predictor, path: Path, condition: str, config: RobotConfig) -> None:
    check_predictor_layout(predictor, path, condition, config.perception)
    slots = len(getattr(config.perception.slot_angles_deg, condition))
    if len(config.scenario.people) > slots:
        raise DataError(
            f"{path}: the scenario has {len(config.scenario.people)} people, the {condition} layout only {slots} slots"
        )


def check_predictor_layout(predictor: Predictor, path: Path, condition: str, perception: PerceptionConfig) -> None:
    """Refuse a predictor (read from ``path``) whose inputs are not the robot's perception of ``condition``.

    Raises
    ------
    DataError
        One line naming ``path``: trained on another experiment, other features, or another number of persons.
    """
    expected = LAYOUT_FEATURES[condition]
    slots = len(getattr(perception.slot_angles_deg, condition))
    if predictor.experiment != condition:
        raise DataError(f"{path}: the predictor was trained on {predictor.experiment!r}, expected {condition!r}")
    if tuple(predictor.feature_names) != tuple(expected):
        raise DataError(
            f"{path}: the predictor expects features {list(predictor.feature_names)}, "
            f"the robot's perception gives {list(expected)}"
        )
    if predictor.n_persons != slots:
        raise DataError(
            f"{path}: the predictor expects {predictor.n_persons} persons, "
            f"robot.perception.slot_angles_deg.{condition} has {slots}"
        )


def _checked_predictor(train: Path, condition: str, config: RobotConfig) -> Predictor:
    """The train stage's predictor of ``condition``, checked against the robot's perception."""
    predictor = load_predictor(train, condition)
    _check_predictor(predictor, predictor_file(train, condition), condition, config)
    return predictor


@dataclass(frozen=True)
class VideoFrames:
    """The scenario at the video's frame times: the same for every condition.

    Attributes
    ----------
    time_s : ndarray, shape (F,)
    track : PeopleTrack
        Where everyone is and what they do.
    poses : PersonPoses
        Their bodies, for the renderer.
    """

    time_s: np.ndarray
    track: PeopleTrack
    poses: PersonPoses

    @classmethod
    def of(cls, config: RobotConfig) -> VideoFrames:
        time_s = np.arange(int(round(config.duration_s * config.fps))) / config.fps
        track = simulate_people(config.scenario, time_s)
        poses = pose_people(track)
        # Nobody waits in sight in the wings (the front camera looks across the robot's left
        # wing): before entering and after leaving, a figure stands below the floor.
        poses.root_pos_m[~track.in_scene] = OFFSTAGE_M
        return cls(time_s, track, poses)


def run(config: RobotConfig, ctx: StageContext) -> str:
    """The robot stage: render one blinded evaluation video per condition.

    Parameters
    ----------
    config : RobotConfig
        The protocol's ``robot`` section.
    ctx : StageContext
        Each condition's predictor is read from the train stage's folder
        ``ctx.inputs["train"]`` (:func:`study.train.files.load_predictor`); outputs go
        to ``ctx.output`` (see the module docstring).

    Returns
    -------
    str
        One summary line: videos, frame rate of rendering and encoding, OpenGL backend,
        and how often each condition's head switched targets.
    """
    train = Path(ctx.inputs["train"])
    conditions = _conditions(config, train)
    out = Path(ctx.output)
    for folder in FOLDERS:
        (out / folder).mkdir(parents=True, exist_ok=True)
    people = [person.name for person in config.scenario.people]
    frames = VideoFrames.of(config)
    _write_scene_csv(out / SCENE_CSV, frames.track, tracked(frames.track, config.perception))

    names = blinded_names(ctx.seed, conditions)
    scene = Scene(people, [person.shirt_rgb for person in config.scenario.people])
    geometry = HeadGeometry.from_scene(scene)
    seconds, switches = 0.0, {}
    for number, condition in enumerate(conditions, start=1):
        with ctx.progress.task(f"robot: {condition} gaze", total=None):
            if condition == AWARENESS:
                gaze = drive_awareness(config, geometry)
            else:
                predictor = _checked_predictor(train, condition, config)
                gaze = drive_gaze(predictor, condition, config, geometry, make_rng(ctx.seed, "perception", condition))
                _log_out_of_range(predictor, condition, gaze.features)
        head, looked = _write_condition_files(out, condition, gaze, frames.time_s, geometry, people)
        switches[condition] = _count_switches(condition, looked)
        seconds += render_video(
            video_file(out, names[condition]),
            scene,
            frames.poses,
            head,
            looked,
            frames.time_s,
            config,
            progress=ctx.progress,
            description=f"robot: rendering video {number}/{len(conditions)}",
        )
    write_blinding(out, names)
    return _summary(config, frames.time_s.size * len(conditions), seconds, switches)


def _write_condition_files(
    out: Path, condition: str, gaze: GazeRun, frame_times: np.ndarray, geometry: HeadGeometry, people: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Write a condition's perception, NAOqi trajectory and targets; return its head angles and looked-at per frame."""
    head = gaze.head_at(frame_times)
    np.save(perception_file(out, condition), gaze.features)
    # The head starts at (0, 0); NAOqi's keys are the frames after the first.
    write_trajectory(trajectory_file(out, condition), angle_interpolation(frame_times[1:], head[1:], geometry.limits))
    looked = gaze.looked[gaze.step_at(frame_times)]
    _write_targets_csv(targets_file(out, condition), gaze, frame_times, looked, head, people)
    return head, looked


def _count_switches(condition: str, looked: np.ndarray) -> int:
    """How often the head changes target over the video; a head that never does is worth a warning."""
    switches = int(np.count_nonzero(np.diff(looked) != 0))
    if switches == 0 and looked.size > 1:
        log.warning(
            "robot: %s: the head stays on one target for the whole video: the model gave the same "
            "answer throughout (trained on too little data?)",
            condition,
        )
    return switches


def _summary(config: RobotConfig, total_frames: int, seconds: float, switches: dict[str, int]) -> str:
    rate = total_frames / seconds if seconds > 0 else float("inf")
    turns = ", ".join(f"{c} {n}" for c, n in switches.items())
    return (
        f"{len(switches)} videos of {config.duration_s:g} s at {config.width_px}x{config.height_px}, "
        f"{total_frames} frames in {seconds:.1f} s ({rate:.0f} fps, {backend_in_use()}); target switches: {turns}"
    )


def _log_out_of_range(predictor: Predictor, condition: str, features: np.ndarray) -> None:
    """Say how much of the perceived scene lies outside what the model was trained on.

    The predictor clamps such values to its training range; a large share means the
    evaluation scene differs from the training animation (say, people standing where no
    one stood in training), and the videos show the model on unfamiliar inputs.
    """
    out_of_range = getattr(predictor, "out_of_range", None)
    if out_of_range is None or features.size == 0:
        return
    outside = out_of_range(features)  # (steps, persons, features)
    share = outside.any(axis=(1, 2)).mean()
    if not share:
        return
    by_feature = outside.any(axis=1).mean(axis=0)
    ranked = sorted(zip(predictor.feature_names, by_feature, strict=True), key=lambda kv: -kv[1])
    worst = ", ".join(f"{name} {100 * value:.0f}%" for name, value in ranked if value > 0)
    log.info(
        "robot: %s: %.0f%% of the perceived frames lie outside the model's training range and are clamped to it (%s)",
        condition,
        100 * share,
        worst,
    )


def render_video(
    path: Path,
    scene: Scene,
    poses: PersonPoses,
    head_rad: np.ndarray,
    looked: np.ndarray,
    frame_times: np.ndarray,
    config: RobotConfig,
    progress: Progress | None = None,
    description: str = "robot: rendering",
    labels: list[str] | None = None,
) -> float:
    """Render and encode one video; returns the seconds it took.

    ``looked`` (person index or AHEAD per frame) only feeds the caption, which names the
    person by ``labels`` (default: the scenario's names and shirt colours).
    """
    if labels is None:
        labels = [person_label(config, k) for k in range(len(scene.people))]
    start = time.perf_counter()
    with FrameRenderer(scene, config.width_px, config.height_px, config.video) as renderer:
        log.info("robot: rendering %s with MUJOCO_GL=%s", path.name, renderer.backend)
        with VideoWriter(
            path, config.width_px, config.height_px, config.fps, config.video.crf, config.video.preset
        ) as writer:
            frames = range(frame_times.size)
            iterator = progress.track(frames, description) if progress is not None else frames
            for i in iterator:
                scene.pose(poses, i, head_rad[i])
                caption = None
                if config.video.caption:
                    who = "straight ahead" if looked[i] == AHEAD else labels[looked[i]]
                    caption = f"{frame_times[i]:6.1f} s   looking at {who}"
                writer.write(renderer.render(caption))
    return time.perf_counter() - start


def _write_targets_csv(
    path: Path, gaze: GazeRun, frame_times: np.ndarray, looked: np.ndarray, head: np.ndarray, people: list[str]
) -> None:
    steps = gaze.step_at(frame_times)
    table = pd.DataFrame(
        {
            "frame": np.arange(frame_times.size),
            "time_s": frame_times,
            "step": steps,
            "predicted": [gaze.target_names[k] for k in gaze.predicted[steps]],
            "predicted_person": [_slot_label(gaze, k, people) for k in gaze.predicted[steps]],
        }
    )
    for k, name in enumerate(gaze.target_names):
        table[f"p_{name}"] = gaze.probabilities[steps, k]
    table["looked_at"] = ["ahead" if k == AHEAD else people[k] for k in looked]
    table["head_yaw_deg"] = np.degrees(head[:, 0])
    table["head_pitch_deg"] = np.degrees(head[:, 1])
    table.to_csv(path, index=False, float_format="%.6g")


def _slot_label(gaze: GazeRun, target: int, people: list[str]) -> str:
    """Who stands in a predictor's target slot: a scene person, ``box`` or ``nobody``."""
    person = int(gaze.slot_person[target])
    if person >= 0:
        return people[person]
    return "box" if gaze.target_names[target] == "box" else "nobody"


def _write_scene_csv(path: Path, track: PeopleTrack, seen: np.ndarray) -> None:
    n_t, n_p = track.in_scene.shape
    names = np.array(track.names)
    partner = track.partner.reshape(-1)
    table = pd.DataFrame(
        {
            "frame": np.repeat(np.arange(n_t), n_p),
            "time_s": np.repeat(track.time_s, n_p),
            "person": np.tile(names, n_t),
            "in_scene": track.in_scene.reshape(-1),
            "tracked": seen.reshape(-1),
            "angle_deg": track.angle_deg.reshape(-1),
            "distance_m": track.distance_m.reshape(-1),
            "action": np.where(
                track.in_scene.reshape(-1), [ACTION_NAMES[int(a)] for a in track.action.reshape(-1)], "absent"
            ),
            "talking": track.talking.reshape(-1),
            "partner": np.where(partner >= 0, names[np.maximum(partner, 0)], ""),
        }
    )
    table.to_csv(path, index=False, float_format="%.6g")
