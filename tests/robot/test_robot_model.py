"""The MJCF files: the Nao's joints and proportions, and every scene steps and renders cleanly."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from study._mujoco import import_mujoco
from study.people.figure import person_path
from study.robot.scene import asset_path, build_scene, head_limits, load_nao

mujoco = import_mujoco()  # with the OpenGL backend study._mujoco chooses, as the stage renders


def test_head_joints_have_the_nao_limits_and_speeds():
    model = load_nao()
    limits = head_limits(model)
    np.testing.assert_allclose(np.degrees(limits.lower_rad), [-119.5, -38.5], atol=1e-9)
    np.testing.assert_allclose(np.degrees(limits.upper_rad), [119.5, 29.5], atol=1e-9)
    np.testing.assert_allclose(limits.max_velocity_rad_s, [8.26797, 7.19407])
    yaw, pitch = model.joint("HeadYaw"), model.joint("HeadPitch")
    np.testing.assert_allclose(model.jnt_axis[yaw.id], [0, 0, 1])
    np.testing.assert_allclose(model.jnt_axis[pitch.id], [0, 1, 0])
    for name in ("HeadYaw", "HeadPitch"):
        actuator = model.actuator(name)
        np.testing.assert_allclose(model.actuator_ctrlrange[actuator.id], model.jnt_range[model.joint(name).id])


def test_nao_proportions():
    model = load_nao()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    head_yaw_z = data.xanchor[model.joint("HeadYaw").id][2]
    eyes_z = data.cam_xpos[model.camera("eyes").id][2]
    # Top of the highest geom and bottom of the lowest, from their bounding boxes.
    tops, bottoms = [], []
    for g in range(model.ngeom):
        centre = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ model.geom_aabb[g, :3]
        half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_aabb[g, 3:]
        tops.append(centre[2] + half[2])
        bottoms.append(centre[2] - half[2])
    assert head_yaw_z == pytest.approx(0.4595, abs=0.005)
    assert eyes_z == pytest.approx(0.52, abs=0.01)
    assert max(tops) == pytest.approx(0.574, abs=0.01)
    assert min(bottoms) == pytest.approx(0.0, abs=1e-3)


def test_model_files_use_default_classes():
    for path, classes in (
        (asset_path("nao.xml"), {"nao", "head_yaw", "head_pitch"}),
        (person_path(), {"person", "skin", "abduct"}),
    ):
        root = ET.parse(path).getroot()
        declared = {element.get("class") for element in root.iter("default")}
        assert classes <= declared
        # Joints of the body tree take their axis and range from classes, not repeated attributes.
        for joint in root.find("worldbody").iter("joint"):
            assert joint.get("range") is None


@pytest.mark.parametrize("people", [0, 1, 3])
def test_every_scene_steps_and_renders_without_warnings(people):
    model = build_scene([f"person_{k + 1}" for k in range(people)]) if people else build_scene([])
    data = mujoco.MjData(model)
    data.ctrl[:] = [0.6, -0.3]
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert all(int(warning.number) == 0 for warning in data.warning)
    assert np.isfinite(data.qpos).all()
    assert data.qpos[model.joint("HeadYaw").qposadr[0]] == pytest.approx(0.6, abs=0.02)
    renderer = mujoco.Renderer(model, 60, 80)
    try:
        renderer.update_scene(data, camera="overview")
        image = renderer.render()
    finally:
        renderer.close()
    assert image.std() > 5  # not a blank frame
    assert all(int(warning.number) == 0 for warning in data.warning)


def test_robot_alone_steps_without_warnings():
    model = load_nao()
    data = mujoco.MjData(model)
    data.ctrl[:] = [-1.0, 0.4]
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert all(int(warning.number) == 0 for warning in data.warning)
