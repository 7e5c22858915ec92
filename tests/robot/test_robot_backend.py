"""MuJoCo's OpenGL backend is chosen in one place (study._mujoco), and only when the robot renders."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys

import pytest

import study.robot
from study._mujoco import choose_backend

OSMESA = {"OSMesa": "libOSMesa.so.8", "EGL": "libEGL.so.1"}


def _libraries(*present: str):
    """A stand-in for ctypes.util.find_library that finds only ``present``."""
    return lambda name: OSMESA[name] if name in present else None


@pytest.fixture
def no_user_choice(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)


def test_the_users_mujoco_gl_comes_first(monkeypatch, no_user_choice):
    monkeypatch.setenv("MUJOCO_GL", "EGL")
    assert choose_backend(_libraries("OSMesa", "EGL")) == "egl"
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    assert choose_backend(_libraries("OSMesa")) == "glfw"


def test_pyopengl_platform_counts_as_the_users_choice(monkeypatch, no_user_choice):
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    assert choose_backend(_libraries("OSMesa", "EGL")) == "egl"


def test_osmesa_then_egl(no_user_choice):
    assert choose_backend(_libraries("OSMesa", "EGL")) == "osmesa"
    assert choose_backend(_libraries("OSMesa")) == "osmesa"
    # Where libOSMesa is missing (a GPU machine without Mesa), EGL is reachable.
    assert choose_backend(_libraries("EGL")) == "egl"
    # Neither: OSMesa, so that MuJoCo's own error names the missing library.
    assert choose_backend(_libraries()) == "osmesa"


_PROBE = """
import json, os, sys
before = dict(os.environ)
import study.robot
import study.robot.config, study.robot.files, study.robot.stage
{after_import}
changed = sorted(k for k in set(before) | set(os.environ) if before.get(k) != os.environ.get(k))
print(json.dumps({{"changed": changed, "mujoco": "mujoco" in sys.modules, "gl": os.environ.get("MUJOCO_GL")}}))
"""


def _probe(after_import: str = "") -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    result = subprocess.run(
        [sys.executable, "-c", _PROBE.format(after_import=after_import)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_importing_the_robot_stage_changes_no_environment_and_loads_no_mujoco():
    assert _probe() == {"changed": [], "mujoco": False, "gl": None}


def test_the_backend_is_chosen_when_the_scene_is_built(no_user_choice):
    found = _probe("from study.robot.scene import load_nao; load_nao()")
    assert found["mujoco"] is True
    # study sets MUJOCO_GL; MuJoCo's own OSMesa or EGL module then sets PYOPENGL_PLATFORM.
    assert "MUJOCO_GL" in found["changed"] and set(found["changed"]) <= {"MUJOCO_GL", "PYOPENGL_PLATFORM"}
    assert found["gl"] == choose_backend()


def test_every_exported_name_resolves():
    assert study.robot.__all__ == sorted(dir(study.robot))
    for name in study.robot.__all__:
        value = getattr(study.robot, name)
        assert value is not None
        # The export table names the module that defines a class or function, not one that re-imports it.
        if inspect.isclass(value) or inspect.isfunction(value):
            assert value.__module__ == study.robot._EXPORTS[name], name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        study.robot.nothing  # noqa: B018
