"""The simulated Nao robot and its evaluation videos (paper sections 3.2.3 and 4.4).

A MuJoCo scene of a Nao-like robot and two or three people who follow the protocol's
scenario; a simulated Kinect 2 that turns the scene into each experiment's features; the
gaze controller that follows each trained predictor; blinded MP4 videos for the survey and
head trajectories that NAOqi's ``ALMotion.angleInterpolation`` replays on a real Nao.

The stage function is :func:`run`; the modules are

* :mod:`study.robot.config` -- the protocol's ``robot`` section,
* :mod:`study.robot.scenario` -- the scenario evaluated on a time grid,
* :mod:`study.robot.pose` -- the people's joint angles,
* :mod:`study.robot.scene` -- the MJCF scene (``assets/``) and its posing,
* :mod:`study.robot.perception` -- the feature matrices,
* :mod:`study.robot.controller` -- target selection and head control,
* :mod:`study.robot.render` -- frames and MP4 files,
* :mod:`study.robot.naoqi` -- the trajectory JSON.
"""

# MuJoCo reads MUJOCO_GL when first imported: choose the backend before anything imports it.
from study.robot import _gl  # noqa: F401  (isort: skip)

from importlib import import_module
from typing import Any

from study.robot.config import (
    ControllerConfig,
    NoiseConfig,
    PerceptionConfig,
    PersonScript,
    RobotConfig,
    ScenarioConfig,
    SceneEvent,
    VideoConfig,
    default_scenario,
)

# Everything but the configuration loads on first use, so that reading a protocol (which
# imports study.robot.config) does not import MuJoCo, ffmpeg and the renderer.
_LAZY = {
    "AHEAD": "controller",
    "HeadGeometry": "controller",
    "aim_head": "controller",
    "select_targets": "controller",
    "track_head": "controller",
    "angle_interpolation": "naoqi",
    "write_trajectory": "naoqi",
    "assign_slots": "perception",
    "perceive": "perception",
    "PersonPoses": "pose",
    "pose_people": "pose",
    "FrameRenderer": "render",
    "VideoWriter": "render",
    "read_video_info": "render",
    "PeopleTrack": "scenario",
    "simulate_people": "scenario",
    "HEAD_JOINTS": "scene",
    "Scene": "scene",
    "build_scene": "scene",
    "head_limits": "scene",
    "load_nao": "scene",
    "GazeRun": "stage",
    "drive_gaze": "stage",
    "run": "stage",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f"study.robot.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'study.robot' has no attribute {name!r}")


__all__ = [
    "AHEAD",
    "HEAD_JOINTS",
    "ControllerConfig",
    "FrameRenderer",
    "GazeRun",
    "HeadGeometry",
    "NoiseConfig",
    "PeopleTrack",
    "PerceptionConfig",
    "PersonPoses",
    "PersonScript",
    "RobotConfig",
    "ScenarioConfig",
    "Scene",
    "SceneEvent",
    "VideoConfig",
    "VideoWriter",
    "aim_head",
    "angle_interpolation",
    "assign_slots",
    "build_scene",
    "default_scenario",
    "drive_gaze",
    "head_limits",
    "load_nao",
    "perceive",
    "pose_people",
    "read_video_info",
    "run",
    "select_targets",
    "simulate_people",
    "track_head",
    "write_trajectory",
]
