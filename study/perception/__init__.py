"""Perception: what a body tracker and a microphone array report -> the person-track stream, frame by frame.

A library below the robot stage (the paper's Kinect 2, section 3.2.3: "the position, sound
direction, and actions of individuals in front of the robot"):

* :mod:`study.perception.joints` -- the sensors' joint sets, axes and documented limits, as data,
* :mod:`study.perception.config` -- ``robot.perception.sensors``: calibration and thresholds,
* :mod:`study.perception.bodies` -- the bodies stream (JSON lines) and the sensor-to-robot transform,
* :mod:`study.perception.actions` -- the action detectors on joint tracks,
* :mod:`study.perception.sound` -- microphone arrays, direction of arrival, voice activity, the talker,
* :mod:`study.perception.chain` -- bodies (and sound) into track-stream frames,
* :mod:`study.perception.naoqi` and :mod:`study.perception.ros4hri` -- what NAOqi's own perception and
  ROS4HRI's topics report, into the same Percepts (their connections: :mod:`study.robot.adapters`),
* :mod:`study.perception.calibration` -- the sensor's pose on the robot from an image of a tag on its torso,
* :mod:`study.perception.simulate` -- what the sensors would report for a simulated scene
  (:mod:`study.perception.simulate_audio`: the array's recording in a reverberant room).
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use (study/_lazy.py).
_EXPORTS = {
    "AZURE_KINECT_JOINTS": "study.perception.joints",
    "JOINT_SETS": "study.perception.joints",
    "KINECT_V2_JOINTS": "study.perception.joints",
    "JointSet": "study.perception.joints",
    "PerceptionConfig": "study.perception.config",
    "SensorPose": "study.perception.config",
    "Body": "study.perception.bodies",
    "BodyFrame": "study.perception.bodies",
    "BodySource": "study.perception.bodies",
    "parse_body_line": "study.perception.bodies",
    "sensor_to_robot": "study.perception.bodies",
    "ActionDetector": "study.perception.actions",
    "ActionThresholds": "study.perception.config",
    "Percept": "study.perception.actions",
    "TrackedArea": "study.perception.actions",
    "MIC_ARRAYS": "study.perception.sound",
    "MicArray": "study.perception.sound",
    "SoundLocalizer": "study.perception.sound",
    "TalkerTracker": "study.perception.sound",
    "read_wav": "study.perception.sound",
    "PerceivedFrame": "study.perception.chain",
    "Perception": "study.perception.chain",
    "perceive_session": "study.perception.chain",
    "NaoqiPeople": "study.perception.naoqi",
    "HriPeople": "study.perception.ros4hri",
    "calibrate": "study.perception.calibration",
    "SimulatedBodies": "study.perception.simulate",
    "simulate_bodies": "study.perception.simulate",
    "simulate_voices": "study.perception.simulate",
    "simulate_recording": "study.perception.simulate_audio",
    "voiced_signal": "study.perception.simulate_audio",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
