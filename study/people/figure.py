"""The figure of one person (``assets/person.xml``), attached to any MuJoCo scene.

The robot's evaluation scene (:mod:`study.robot.scene`) and the stimuli's room
(:mod:`study.stimuli.scene`) use the same figure, posed by :mod:`study.people.pose`.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib.resources import as_file, files
from pathlib import Path

from study._mujoco import import_mujoco

ASSETS = files("study.people") / "assets"


def person_path() -> Path:
    """The path of the figure's MJCF file (``assets/person.xml``)."""
    with as_file(ASSETS / "person.xml") as path:
        return Path(path)


def attach_people(spec, people: Sequence[str], shirts: Sequence[Sequence[float]]) -> None:
    """Add one figure per person to a ``mujoco.MjSpec``, in place.

    Parameters
    ----------
    spec : mujoco.MjSpec
        Any scene: the robot's or the stimuli's.
    people : sequence of str
        Person names; each figure's elements are prefixed ``<name>/``.
    shirts : sequence of RGB triples
        One shirt colour per person.
    """
    mujoco = import_mujoco()
    for name, rgb in zip(people, shirts, strict=True):
        # attach_body moves the body out of its spec, so every person gets a fresh copy.
        person = mujoco.MjSpec.from_file(str(person_path()))
        spec.worldbody.add_frame().attach_body(person.body("person"), f"{name}/", "")
        spec.material(f"{name}/shirt").rgba = [*rgb, 1.0]
