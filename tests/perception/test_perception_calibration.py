"""The tag calibration on images synthesised at a known pose: the marker drawn, warped by the pose's homography."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml

from study.cli import main
from study.errors import DataError
from study.perception.calibration import Intrinsics, calibrate, camera_from_tag, marker_corners
from study.perception.config import SensorPose

# Kinect v2's colour camera, 1920 x 1080 (libfreenect2's default colour parameters).
KINECT_COLOUR = Intrinsics(1081.37, 1081.37, 959.5, 539.5)
TAG = SensorPose(position_m=(0.06, 0.0, 0.05))  # on the chest, facing forward
SIDE_M = 0.12
SUPERSAMPLE = 8


def synthesise(camera: SensorPose, tag: SensorPose = TAG, tag_id: int = 3, side_m: float = SIDE_M) -> np.ndarray:
    """What the camera at ``camera`` sees of the tag at ``tag``: the marker warped onto a white 1920 x 1080 image."""
    marker = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), tag_id, 600)
    rotation, translation = camera_from_tag(tag, camera)
    corners, _ = cv2.projectPoints(
        marker_corners(side_m), cv2.Rodrigues(rotation)[0], translation, KINECT_COLOUR.matrix(), np.zeros(4)
    )
    # The marker image's outer corners (pixel centres at integers: its edge is half a pixel out), warped
    # onto an image 8 times finer and averaged down, so that an edge's pixels are grey in proportion to
    # how much of them it covers, as a lens's would be.
    source = np.float32([[-0.5, -0.5], [599.5, -0.5], [599.5, 599.5], [-0.5, 599.5]])
    fine = (corners.reshape(4, 2) + 0.5) * SUPERSAMPLE - 0.5
    homography = cv2.getPerspectiveTransform(source, fine.astype(np.float32))
    size = (1920 * SUPERSAMPLE, 1080 * SUPERSAMPLE)
    sharp = cv2.warpPerspective(marker, homography, size, flags=cv2.INTER_NEAREST, borderValue=255)
    return cv2.resize(sharp, (1920, 1080), interpolation=cv2.INTER_AREA)


def _error(found: SensorPose, true: SensorPose) -> tuple[float, float]:
    """Position error (m) and the angle of the rotation between the two poses (deg)."""
    from scipy.spatial.transform import Rotation

    def turn(p: SensorPose) -> Rotation:
        return Rotation.from_euler("ZYX", [p.yaw_deg, p.pitch_deg, p.roll_deg], degrees=True)

    moved = float(np.linalg.norm(np.subtract(found.position_m, true.position_m)))
    return moved, float(np.degrees((turn(found).inv() * turn(true)).magnitude()))


@pytest.mark.parametrize(
    ("camera", "tag"),
    [
        # A Kinect 1.2 m in front of the robot, a little to its left, facing it and looking down 6 deg.
        (SensorPose(position_m=(1.2, 0.25, 0.35), yaw_deg=-168.0, pitch_deg=6.0, roll_deg=1.5), TAG),
        # Beside the robot, 0.8 m to its right, seeing the tag at 35 deg; the tag tilted back 10 deg.
        (
            SensorPose(position_m=(0.9, -0.8, 0.6), yaw_deg=140.0, pitch_deg=15.0, roll_deg=-2.0),
            SensorPose(position_m=(0.06, 0.0, 0.05), pitch_deg=-10.0),
        ),
    ],
)
def test_the_sensor_pose_is_recovered_within_a_centimetre_and_a_degree(camera, tag, tmp_path):
    path = tmp_path / "tag.png"
    cv2.imwrite(str(path), synthesise(camera, tag))
    found = calibrate(path, KINECT_COLOUR, SIDE_M, tag, tag_id=3)
    moved, turned = _error(found.pose, camera)
    assert moved < 0.01 and turned < 1.0, (found.pose, moved, turned)
    assert found.reprojection_px < 0.5
    assert found.distance_m == pytest.approx(float(np.linalg.norm(camera_from_tag(tag, camera)[1])), abs=0.01)
    assert found.yaml().startswith("pose: {position_m: [")


def test_an_image_without_the_tag_is_one_line_naming_it(tmp_path):
    path = tmp_path / "other.png"
    cv2.imwrite(str(path), synthesise(SensorPose(position_m=(1.2, 0.0, 0.3), yaw_deg=180.0), tag_id=7))
    with pytest.raises(DataError, match=rf"^{path}: no DICT_4X4_50 tag 3 found \(tags \[7\] seen\)$"):
        calibrate(path, KINECT_COLOUR, SIDE_M, TAG, tag_id=3)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 255, np.uint8))
    with pytest.raises(DataError, match=r"no DICT_4X4_50 tag 0 found \(no tag seen\)$"):
        calibrate(blank, KINECT_COLOUR, SIDE_M, TAG)
    (tmp_path / "not.png").write_text("no image")
    with pytest.raises(DataError, match=r"not.png: not an image OpenCV can read$"):
        calibrate(tmp_path / "not.png", KINECT_COLOUR, SIDE_M, TAG)


def test_the_command_prints_the_pose_block_to_paste(tmp_path, capsys, repo_root):
    camera = SensorPose(position_m=(1.2, 0.25, 0.35), yaw_deg=-168.0, pitch_deg=6.0, roll_deg=1.5)
    image = tmp_path / "tag.png"
    cv2.imwrite(str(image), synthesise(camera))
    protocol = repo_root / "protocols" / "demo.yaml"
    args = ["--image", image, "--tag-size", SIDE_M, "--intrinsics", "1081.37,1081.37,959.5,539.5"]
    status = main(["robot", "calibrate", str(protocol), *map(str, args), "--tag-pose", "0.06,0,0.05", "--tag-id", "3"])
    out = capsys.readouterr().out.strip().splitlines()
    assert status == 0
    assert out[0].startswith(f"# {image}: the colour camera 1.21 m from the tag")
    block = yaml.safe_load(out[1])["pose"]
    found = SensorPose(**block)
    assert _error(found, camera)[0] < 0.01 and _error(found, camera)[1] < 1.0
    status = main(["robot", "calibrate", str(protocol), *map(str, args), "--tag-pose", "0.06,0"])
    assert status == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith("--tag-pose 0.06,0: expected X,Y,Z[,YAW,PITCH,ROLL] (metres, degrees; the robot's torso frame)")
    )
