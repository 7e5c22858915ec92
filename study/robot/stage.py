"""The robot stage: one evaluation video per condition, blinded, with NAOqi trajectories.

For each condition (the screen-trained and the VR-trained predictor, :mod:`study.robot.predictors`)
the same scenario is perceived in that predictor's layout, the predictor picks a target every
frame and the gaze controller turns the head (:mod:`study.robot.gaze`); the scene is rendered to
an MP4 whose name does not tell the condition (:mod:`study.robot.video`). The ``awareness``
condition (the baseline, :mod:`study.robot.awareness`) picks its targets from the people's stimuli
instead, and the same controller turns the head. Beside the videos go ``blinding.json`` (the only
place that names each video's condition), and per condition the perception, the trajectory and
the targets, and the scene's ground truth (:mod:`study.robot.outputs`); with
``robot.perception.source: simulated`` the predictors read what the perception chain computes
from simulated sensors (:mod:`study.robot.sensed`) and ``perception/accuracy.json`` scores it
against the truth. With ``robot.films`` the stage renders nothing: it imports the filmed
sessions, blinded the same way (:mod:`study.robot.films`). The files are those of
:data:`study.robot.files.PUBLISHES`.
"""

from __future__ import annotations

from pathlib import Path

from study._mujoco import backend_in_use
from study.context import StageContext
from study.robot.config import RobotConfig
from study.robot.controller import HeadGeometry
from study.robot.files import (
    FOLDERS,
    SCENE_CSV,
    PerceptionAccuracy,
    blinded_names,
    video_file,
    write_accuracy,
    write_blinding,
)
from study.robot.films import import_films
from study.robot.gaze import GazeRun, drive_awareness, drive_gaze, target_switches
from study.robot.outputs import write_condition_files, write_scene_csv
from study.robot.perception import tracked
from study.robot.predictors import AWARENESS, checked_predictor, log_out_of_range, select_conditions
from study.robot.scene import Scene
from study.robot.video import VideoFrames, render_video
from study.seeds import make_rng


def run(config: RobotConfig, ctx: StageContext) -> str:
    """The robot stage: render one blinded evaluation video per condition.

    Parameters
    ----------
    config : RobotConfig
        The scenario, the conditions, the perception, the controller and the video settings.
    ctx : StageContext
        Each condition's predictor is read from the train stage's folder
        ``ctx.inputs["train"]`` (:func:`study.train.files.load_predictor`); outputs go
        to ``ctx.output`` (see the module docstring).

    Returns
    -------
    str
        One summary line: videos, frame rate of rendering and encoding, OpenGL backend,
        and how often each condition's head switched targets (filmed: what was done to each film).
    """
    if config.films is not None:
        return import_films(config.films, config.duration_s, Path(ctx.output), ctx.seed, ctx.progress)
    train = Path(ctx.inputs["train"])
    conditions = select_conditions(config, train)
    out = Path(ctx.output)
    for folder in FOLDERS:
        (out / folder).mkdir(parents=True, exist_ok=True)
    people = [person.name for person in config.scenario.people]
    frames = VideoFrames.of(config)
    write_scene_csv(out / SCENE_CSV, frames.track, tracked(frames.track, config.perception))

    names = blinded_names(ctx.seed, conditions)
    scene = Scene(people, [person.shirt_rgb for person in config.scenario.people])
    geometry = HeadGeometry.from_scene(scene)
    seconds, switches = 0.0, dict[str, int]()
    accuracies: list[PerceptionAccuracy] = []
    for number, condition in enumerate(conditions, start=1):
        gaze = _gaze(condition, config, train, geometry, ctx)
        write_condition_files(out, condition, gaze, frames.time_s, geometry, people)
        if gaze.accuracy is not None:
            accuracies.append(gaze.accuracy)
        looked = gaze.looked_at(frames.time_s)
        switches[condition] = target_switches(condition, looked)
        seconds += render_video(
            video_file(out, names[condition]),
            scene,
            frames.poses,
            gaze.head_at(frames.time_s),
            looked,
            frames.time_s,
            config,
            progress=ctx.progress,
            description=f"robot: rendering video {number}/{len(conditions)}",
        )
    if accuracies:
        write_accuracy(out, accuracies)
    write_blinding(out, names)
    return _summary(config, frames.time_s.size * len(conditions), seconds, switches)


def _gaze(condition: str, config: RobotConfig, train: Path, geometry: HeadGeometry, ctx: StageContext) -> GazeRun:
    """The gaze of one condition: the awareness baseline's, or its checked predictor's on a perception of its own."""
    with ctx.progress.task(f"robot: {condition} gaze", total=None):
        if condition == AWARENESS:
            return drive_awareness(config, geometry)
        predictor = checked_predictor(train, condition, config)
        rng, sensor_rng = make_rng(ctx.seed, "perception", condition), make_rng(ctx.seed, "sensors", condition)
        gaze = drive_gaze(predictor, condition, config, geometry, rng, sensor_rng)
        log_out_of_range(predictor, condition, gaze.features)
        return gaze


def _summary(config: RobotConfig, total_frames: int, seconds: float, switches: dict[str, int]) -> str:
    rate = total_frames / seconds if seconds > 0 else float("inf")
    turns = ", ".join(f"{c} {n}" for c, n in switches.items())
    return (
        f"{len(switches)} videos of {config.duration_s:g} s at {config.width_px}x{config.height_px}, "
        f"{total_frames} frames in {seconds:.1f} s ({rate:.0f} fps, {backend_in_use()}); target switches: {turns}"
    )
