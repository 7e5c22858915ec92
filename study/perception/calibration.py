"""The sensor's pose on the robot from one image of an ArUco tag fixed at a known pose on the robot's torso.

The sensor's colour camera sees the tag; OpenCV's ArUco detector finds its four corners
(sub-pixel refined) and ``cv2.solvePnP`` with ``SOLVEPNP_IPPE_SQUARE`` (the method for a square
marker, Collins & Bartoli 2014) gives the tag's pose in the camera. With the tag's pose in the
torso frame, that is the camera's pose in the torso frame, written as the protocol's
:class:`~study.perception.config.SensorPose` (``robot.perception.sensors.pose``).

Frames. The camera's optical frame is OpenCV's (x right, y down, z out of the lens); a sensor
pose is in x forward, y left, z up at the sensor. The tag's frame is OpenCV's marker frame
(x to the right of the printed tag as one faces it, y up, z out of its face); a tag's pose on
the robot is given the same way as a sensor's, for its face's axes turned to x out of the face,
y to the tag's own left, z up: a tag on the robot's chest facing forward has yaw, pitch and roll 0.

The colour camera is not the body tracker's depth camera: a Kinect v2's colour lens sits about
5 cm beside its depth lens (see docs/perception.md, "Calibrating the sensor with a tag").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from study.errors import DataError
from study.perception.config import SensorPose

OPTICAL_TO_FLU = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""A camera's optical axes (x right, y down, z out) into x forward, y left, z up."""
MARKER_TO_FLU = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""A marker's axes (x right as one faces it, y up, z out of the face) into the tag's forward, left, up."""


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera with OpenCV's distortion coefficients (k1, k2, p1, p2[, k3])."""

    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()

    @classmethod
    def parse(cls, text: str) -> Intrinsics:
        """``FX,FY,CX,CY[,K1,K2,P1,P2[,K3]]`` (pixels), as ``--intrinsics`` takes it.

        Examples
        --------
        >>> Intrinsics.parse("1081.4,1081.4,959.5,539.5")
        Intrinsics(fx=1081.4, fy=1081.4, cx=959.5, cy=539.5, distortion=())
        >>> Intrinsics.parse("1081,1081,960")
        Traceback (most recent call last):
        ...
        study.errors.DataError: --intrinsics 1081,1081,960: expected FX,FY,CX,CY[,K1,K2,P1,P2[,K3]] (pixels)
        """
        try:
            values = [float(part) for part in text.split(",")]
        except ValueError:
            values = []
        if len(values) not in (4, 8, 9) or not np.all(np.isfinite(values)) or min(values[:2]) <= 0:
            raise DataError(f"--intrinsics {text}: expected FX,FY,CX,CY[,K1,K2,P1,P2[,K3]] (pixels)")
        return cls(values[0], values[1], values[2], values[3], distortion=tuple(values[4:]))

    def matrix(self) -> np.ndarray:
        """The camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def coefficients(self) -> np.ndarray:
        return np.array(self.distortion or (0.0, 0.0, 0.0, 0.0), dtype=float)


def parse_pose(text: str, flag: str = "--tag-pose") -> SensorPose:
    """``X,Y,Z[,YAW,PITCH,ROLL]`` (metres, degrees; the torso frame) as a pose.

    Examples
    --------
    >>> parse_pose("0.06,0,0.05").position_m, parse_pose("0.06,0,0.05,0,10,0").pitch_deg
    ((0.06, 0.0, 0.05), 10.0)
    """
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (3, 6) or not np.all(np.isfinite(values)):
        raise DataError(f"{flag} {text}: expected X,Y,Z[,YAW,PITCH,ROLL] (metres, degrees; the robot's torso frame)")
    yaw, pitch, roll = values[3:] or (0.0, 0.0, 0.0)
    try:
        return SensorPose(position_m=(values[0], values[1], values[2]), yaw_deg=yaw, pitch_deg=pitch, roll_deg=roll)
    except ValidationError as error:
        first = error.errors()[0]
        raise DataError(f"{flag} {text}: {first['loc'][0]}: {first['msg']}") from None


def _rotation(pose: SensorPose) -> np.ndarray:
    return Rotation.from_euler("ZYX", [pose.yaw_deg, pose.pitch_deg, pose.roll_deg], degrees=True).as_matrix()


def marker_corners(size_m: float) -> np.ndarray:
    """The tag's corners in its marker frame, in the order ArUco reports them (top left, clockwise)."""
    half = size_m / 2
    return np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])


def camera_from_tag(tag_pose: SensorPose, camera_pose: SensorPose) -> tuple[np.ndarray, np.ndarray]:
    """The marker-to-optical transform ``(R, t)`` for a camera and a tag at their poses (for synthesising views)."""
    r_tag, p_tag = _rotation(tag_pose) @ MARKER_TO_FLU, np.asarray(tag_pose.position_m)
    r_cam, p_cam = _rotation(camera_pose) @ OPTICAL_TO_FLU, np.asarray(camera_pose.position_m)
    return r_cam.T @ r_tag, r_cam.T @ (p_tag - p_cam)


def sensor_pose(r_ct: np.ndarray, t_ct: np.ndarray, tag_pose: SensorPose) -> SensorPose:
    """The camera's pose on the robot from the tag's pose in the camera (``x_cam = r_ct x_tag + t_ct``).

    Examples
    --------
    >>> tag = SensorPose(position_m=(0.06, 0.0, 0.05))
    >>> camera = SensorPose(position_m=(1.5, 0.3, 0.4), yaw_deg=-170.0, pitch_deg=8.0, roll_deg=1.0)
    >>> found = sensor_pose(*camera_from_tag(tag, camera), tag)
    >>> [round(v, 6) for v in (*found.position_m, found.yaw_deg, found.pitch_deg, found.roll_deg)]
    [1.5, 0.3, 0.4, -170.0, 8.0, 1.0]
    """
    r_tag, p_tag = _rotation(tag_pose) @ MARKER_TO_FLU, np.asarray(tag_pose.position_m)
    r_optical = r_tag @ r_ct.T
    position = p_tag - r_optical @ t_ct
    yaw, pitch, roll = Rotation.from_matrix(r_optical @ OPTICAL_TO_FLU.T).as_euler("ZYX", degrees=True)
    return SensorPose(
        position_m=(float(position[0]), float(position[1]), float(position[2])),
        yaw_deg=float(yaw),
        pitch_deg=float(pitch),
        roll_deg=float(roll),
    )


@dataclass(frozen=True)
class Calibration:
    """What one image of the tag gave."""

    pose: SensorPose
    """The colour camera's pose in the robot's torso frame."""
    reprojection_px: float
    """RMS distance of the detected corners from the tag projected at the found pose."""
    distance_m: float
    """From the camera to the tag."""

    def yaml(self) -> str:
        """The pose as the protocol's ``pose`` block (centimetres and tenths of a degree are what it holds)."""
        p = self.pose
        position = ", ".join(f"{v:.3f}" for v in p.position_m)
        return (
            f"pose: {{position_m: [{position}], yaw_deg: {p.yaw_deg:.1f}, "
            f"pitch_deg: {p.pitch_deg:.1f}, roll_deg: {p.roll_deg:.1f}}}"
        )


def _dictionary(name: str):
    import cv2

    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        raise DataError(
            f"--dictionary {name}: not an ArUco dictionary of OpenCV (e.g. DICT_4X4_50, DICT_APRILTAG_36h11)"
        )
    return cv2.aruco.getPredefinedDictionary(code)


def calibrate(
    image: Path | np.ndarray,
    intrinsics: Intrinsics,
    tag_size_m: float,
    tag_pose: SensorPose,
    tag_id: int = 0,
    dictionary: str = "DICT_4X4_50",
) -> Calibration:
    """The camera's pose on the robot from an image of tag ``tag_id`` (``tag_size_m``: its black square's side).

    Raises
    ------
    DataError
        One line naming the image: unreadable, or the tag not found in it.
    """
    import cv2

    name = str(image) if isinstance(image, Path) else "the image"
    if isinstance(image, Path):
        pixels = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
        if pixels is None:
            raise DataError(f"{image}: not an image OpenCV can read")
    else:
        pixels = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if not tag_size_m > 0:
        raise DataError(f"--tag-size {tag_size_m}: expected the tag's side in metres, above 0")
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(_dictionary(dictionary), parameters)
    corners, ids, _ = detector.detectMarkers(pixels)
    found = [] if ids is None else [int(i) for i in ids.ravel()]
    if tag_id not in found:
        seen = f"tags {found} seen" if found else "no tag seen"
        raise DataError(f"{name}: no {dictionary} tag {tag_id} found ({seen})")
    points = corners[found.index(tag_id)].reshape(4, 2).astype(float)
    objects = marker_corners(tag_size_m)
    k, d = intrinsics.matrix(), intrinsics.coefficients()
    ok, rvec, tvec = cv2.solvePnP(objects, points, k, d, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        raise DataError(f"{name}: the tag's pose could not be solved from its corners")
    projected, _ = cv2.projectPoints(objects, rvec, tvec, k, d)
    error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - points) ** 2, axis=1))))
    r_ct = cv2.Rodrigues(rvec)[0]
    return Calibration(sensor_pose(r_ct, tvec.ravel(), tag_pose), error, float(np.linalg.norm(tvec)))


__all__ = [
    "Calibration",
    "Intrinsics",
    "calibrate",
    "camera_from_tag",
    "marker_corners",
    "parse_pose",
    "sensor_pose",
]
