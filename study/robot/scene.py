"""The MuJoCo evaluation scene: the Nao (assets/nao.xml, assets/scene.xml) and the people.

MuJoCo is imported by the functions that need it, through :func:`study._mujoco.import_mujoco`
(which chooses the OpenGL backend first), so that importing this module neither loads
MuJoCo nor changes the environment.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import as_file, files
from pathlib import Path

import numpy as np

from study._mujoco import import_mujoco
from study.people.figure import attach_people
from study.people.pose import PERSON_JOINTS, PersonPoses

ASSETS = files("study.robot") / "assets"
"""The folder of the MJCF files."""

HEAD_JOINTS = ("HeadYaw", "HeadPitch")
"""The robot's joints, in NAOqi's names (the trajectory JSON uses the same)."""

SHIRT_RGB = ((0.80, 0.25, 0.20), (0.22, 0.58, 0.30), (0.20, 0.40, 0.80))
"""Default shirt colours of persons 1-3: red, green, blue (captions name them)."""

COLOUR_NAMES = {SHIRT_RGB[0]: "red", SHIRT_RGB[1]: "green", SHIRT_RGB[2]: "blue"}

SPEECH_ALPHA = 0.92


def asset_path(name: str) -> Path:
    """The path of one of the robot's MJCF files (``nao.xml``, ``scene.xml``)."""
    with as_file(ASSETS / name) as path:
        return Path(path)


def load_nao():
    """The robot alone (``nao.xml``), as a ``mujoco.MjModel``."""
    mujoco = import_mujoco()
    return mujoco.MjModel.from_xml_path(str(asset_path("nao.xml")))


def build_scene(people: list[str] | tuple[str, ...] = (), shirts: list | tuple | None = None):
    """The evaluation scene with one figure per person.

    Parameters
    ----------
    people : sequence of str
        Person names; each figure's elements are prefixed ``<name>/``.
    shirts : sequence of RGB triples, optional
        One shirt colour per person (default :data:`SHIRT_RGB`).

    Returns
    -------
    mujoco.MjModel
    """
    mujoco = import_mujoco()
    spec = mujoco.MjSpec.from_file(str(asset_path("scene.xml")))
    chosen = list(shirts) if shirts is not None else []
    chosen += [None] * (len(people) - len(chosen))
    attach_people(spec, people, [rgb or SHIRT_RGB[k % len(SHIRT_RGB)] for k, rgb in enumerate(chosen)])
    return spec.compile()


@dataclass(frozen=True)
class HeadLimits:
    """The robot's head joints as the model defines them (radians, rad/s)."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    max_velocity_rad_s: np.ndarray


def head_limits(model) -> HeadLimits:
    """Joint ranges and speed limits of HeadYaw and HeadPitch, read from the model (a ``mujoco.MjModel``)."""
    ranges = np.array([model.jnt_range[model.joint(name).id] for name in HEAD_JOINTS])
    speeds = np.array([model.numeric(f"{name}_max_velocity").data[0] for name in HEAD_JOINTS])
    return HeadLimits(ranges[:, 0].copy(), ranges[:, 1].copy(), speeds)


class Scene:
    """A compiled scene and the addresses needed to pose it frame by frame.

    Parameters
    ----------
    people : sequence of str
        Person names, in the order of the track's columns.
    shirts : sequence of RGB triples, optional
    """

    def __init__(self, people: tuple[str, ...] | list[str] = (), shirts: list | tuple | None = None) -> None:
        self.people = tuple(people)
        self._mujoco = import_mujoco()  # kept: pose() runs once per frame
        self.model = build_scene(self.people, shirts)
        self.data = self._mujoco.MjData(self.model)
        m = self.model
        self.head_qpos = np.array([m.joint(name).qposadr[0] for name in HEAD_JOINTS])
        self.mocap = np.array([m.body(f"{name}/person").mocapid[0] for name in self.people], dtype=int)
        self.person_qpos = np.array(
            [[m.joint(f"{name}/{joint}").qposadr[0] for joint in PERSON_JOINTS] for name in self.people], dtype=int
        ).reshape(len(self.people), len(PERSON_JOINTS))
        self.speech_geoms = np.array(
            [[m.geom(f"{name}/{geom}").id for geom in ("speech", "speech_tail")] for name in self.people], dtype=int
        ).reshape(len(self.people), 2)
        self.limits = head_limits(m)
        self.eyes_camera = m.camera("eyes").id
        self.overview_camera = m.camera("overview").id

    def pose(self, poses: PersonPoses | None, frame: int, head_rad: np.ndarray) -> None:
        """Put the people at ``poses[frame]`` and the robot's head at (yaw, pitch); update positions.

        Only kinematics are computed (no dynamics, no collisions): the scene is animated, not simulated.
        """
        m, d = self.model, self.data
        if poses is not None and self.people:
            d.mocap_pos[self.mocap] = poses.root_pos_m[frame]
            d.mocap_quat[self.mocap] = poses.root_quat[frame]
            d.qpos[self.person_qpos] = poses.joints_rad[frame]
            alpha = np.where(poses.speaking[frame], SPEECH_ALPHA, 0.0)
            m.geom_rgba[self.speech_geoms, 3] = alpha[:, None]
        d.qpos[self.head_qpos] = np.clip(head_rad, self.limits.lower_rad, self.limits.upper_rad)
        self._mujoco.mj_kinematics(m, d)
        self._mujoco.mj_camlight(m, d)

    def eyes_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's eye camera: world position and viewing direction (unit vector)."""
        d = self.data
        position = d.cam_xpos[self.eyes_camera].copy()
        # A MuJoCo camera looks along the -z axis of its frame.
        forward = -d.cam_xmat[self.eyes_camera].reshape(3, 3)[:, 2]
        return position, forward
