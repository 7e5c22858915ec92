"""The simulated Nao robot and its evaluation videos (paper sections 3.2.3 and 4.4).

A MuJoCo scene of a Nao-like robot and two or three people who follow the protocol's
scenario; a simulated Kinect 2 that turns the scene into each experiment's features; the
gaze controller that follows each trained predictor; blinded MP4 videos for the survey and
head trajectories that NAOqi's ``ALMotion.angleInterpolation`` replays on a real Nao.

The stage's entry point is :func:`study.robot.stage.run` (the runner calls it); the modules are

* :mod:`study.robot.config` -- the protocol's ``robot`` section,
* :mod:`study.robot.scenario` -- the scenario evaluated on a time grid,
* :mod:`study.people` -- the people's track, figure and joint angles (shared with the stimuli),
* :mod:`study.robot.scene` -- the MJCF scene (``assets/``) and its posing,
* :mod:`study.robot.perception` -- the feature matrices,
* :mod:`study.robot.controller` -- target selection and head control,
* :mod:`study.robot.predictors` -- the conditions filmed, and each one's predictor, loaded and checked,
* :mod:`study.robot.gaze` -- each condition's gaze over the scenario: perception, predictor, controller,
* :mod:`study.robot.render` -- frames and MP4 files,
* :mod:`study.robot.video` -- the evaluation video: the scenario at the frame times, rendered and encoded,
* :mod:`study.robot.outputs` -- each condition's perception, trajectory and targets, and the scene's table,
* :mod:`study.robot.awareness` -- the baseline condition: a stimulus-driven tracker modelled on ALBasicAwareness,
* :mod:`study.robot.naoqi` -- the trajectory JSON, and a real Nao over NAOqi (pre-flight, undo, playback),
* :mod:`study.robot.tracks` -- the person-track stream of ``study robot live``, and what every frame source meets,
* :mod:`study.robot.perceived` -- the frame sources of ``study robot live --perception``: a bodies stream perceived,
* :mod:`study.robot.adapters` -- NAOqi's own perception and ROS4HRI's topics as frame sources of the live loop,
* :mod:`study.robot.live` -- the per-frame live gaze loop, on a Nao or the simulated one,
* :mod:`study.robot.films` -- filmed sessions as the survey's videos (``robot.films``), checked and blinded,
* :mod:`study.robot.files` -- the files the stage publishes, and the survey's loader of its videos.
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use (study/_lazy.py): reading a
# protocol imports study.robot.config, and must not import MuJoCo, ffmpeg or the renderer.
_EXPORTS = {
    "PUBLISHES": "study.robot.files",
    "AHEAD": "study.robot.controller",
    "AwarenessConfig": "study.robot.config",
    "BodiesPerceptionSource": "study.robot.perceived",
    "ControllerConfig": "study.robot.config",
    "FilmsConfig": "study.robot.config",
    "FrameRenderer": "study.robot.render",
    "FrameSource": "study.robot.tracks",
    "GazeRun": "study.robot.gaze",
    "HEAD_JOINTS": "study.robot.scene",
    "HeadGeometry": "study.robot.controller",
    "NaoqiPerception": "study.robot.adapters",
    "NoiseConfig": "study.robot.config",
    "PeopleTrack": "study.people.track",
    "PerceptionConfig": "study.robot.config",
    "PersonPoses": "study.people.pose",
    "PersonScript": "study.robot.config",
    "RobotConfig": "study.robot.config",
    "Ros4hriPerception": "study.robot.adapters",
    "ScenarioConfig": "study.robot.config",
    "Scene": "study.robot.scene",
    "SceneEvent": "study.robot.config",
    "VideoConfig": "study.robot.config",
    "VideoWriter": "study._video",
    "aim_head": "study.robot.controller",
    "angle_interpolation": "study.robot.naoqi",
    "assign_slots": "study.robot.perception",
    "build_scene": "study.robot.scene",
    "default_scenario": "study.robot.config",
    "drive_awareness": "study.robot.gaze",
    "drive_gaze": "study.robot.gaze",
    "head_limits": "study.robot.scene",
    "load_nao": "study.robot.scene",
    "open_perception": "study.robot.perceived",
    "perceive": "study.robot.perception",
    "pose_people": "study.people.pose",
    "read_video_info": "study._video",
    "select_targets": "study.robot.controller",
    "simulate_people": "study.robot.scenario",
    "track_head": "study.robot.controller",
    "write_trajectory": "study.robot.naoqi",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
