"""The body-tracking sensors perception reads: their joint sets, axes and documented limits, as data.

Joint names and order are the vendors' own:

* Kinect v2: the 25 values of ``JointType`` (Kinect for Windows SDK 2.0, "JointType
  Enumeration", https://learn.microsoft.com/en-us/previous-versions/windows/kinect/dn758662(v=ieb.10)),
  camera space in metres, x to the sensor's left, y up, z out of the sensor ("Coordinate mapping",
  https://learn.microsoft.com/en-us/previous-versions/windows/kinect/dn785530(v=ieb.10)).
* Azure Kinect and Orbbec Femto: the 32 values of ``k4abt_joint_id_t`` (Azure Kinect body tracking
  joints, https://learn.microsoft.com/en-us/azure/kinect-dk/body-joints; the Orbbec Femto cameras run
  the same body tracking SDK through Orbbec's K4A wrapper), depth camera space, x right, y down,
  z out of the sensor ("Azure Kinect DK coordinate systems",
  https://learn.microsoft.com/en-us/azure/kinect-dk/coordinate-systems). The SDK reports millimetres;
  the bodies stream carries metres.

Detectors never spell a vendor's joint names: they ask a :class:`JointSet` for a role
(``"shoulder_l"``, ``"hand_r"``, ...), so one detector serves every sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINECT_V2_JOINTS = (
    "SpineBase",
    "SpineMid",
    "Neck",
    "Head",
    "ShoulderLeft",
    "ElbowLeft",
    "WristLeft",
    "HandLeft",
    "ShoulderRight",
    "ElbowRight",
    "WristRight",
    "HandRight",
    "HipLeft",
    "KneeLeft",
    "AnkleLeft",
    "FootLeft",
    "HipRight",
    "KneeRight",
    "AnkleRight",
    "FootRight",
    "SpineShoulder",
    "HandTipLeft",
    "ThumbLeft",
    "HandTipRight",
    "ThumbRight",
)
"""Kinect v2's ``JointType`` values, in enumeration order (0-24)."""

AZURE_KINECT_JOINTS = (
    "PELVIS",
    "SPINE_NAVEL",
    "SPINE_CHEST",
    "NECK",
    "CLAVICLE_LEFT",
    "SHOULDER_LEFT",
    "ELBOW_LEFT",
    "WRIST_LEFT",
    "HAND_LEFT",
    "HANDTIP_LEFT",
    "THUMB_LEFT",
    "CLAVICLE_RIGHT",
    "SHOULDER_RIGHT",
    "ELBOW_RIGHT",
    "WRIST_RIGHT",
    "HAND_RIGHT",
    "HANDTIP_RIGHT",
    "THUMB_RIGHT",
    "HIP_LEFT",
    "KNEE_LEFT",
    "ANKLE_LEFT",
    "FOOT_LEFT",
    "HIP_RIGHT",
    "KNEE_RIGHT",
    "ANKLE_RIGHT",
    "FOOT_RIGHT",
    "HEAD",
    "NOSE",
    "EYE_LEFT",
    "EAR_LEFT",
    "EYE_RIGHT",
    "EAR_RIGHT",
)
"""Azure Kinect body tracking's ``k4abt_joint_id_t`` values, in enumeration order (0-31)."""

ROLES = (
    "pelvis",
    "chest",
    "neck",
    "head",
    "shoulder_l",
    "elbow_l",
    "wrist_l",
    "hand_l",
    "shoulder_r",
    "elbow_r",
    "wrist_r",
    "hand_r",
)
"""What the detectors read, by role; every sensor names a joint for each."""

# x forward, y left, z up (the robot's convention) from each sensor's own axes.
_X_LEFT_Y_UP_Z_OUT = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_X_RIGHT_Y_DOWN_Z_OUT = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class JointSet:
    """One sensor's joints, axes and the range and field of view its vendor documents.

    Attributes
    ----------
    name : str
    joints : tuple of str
        Joint names in the order the sensor reports them.
    roles : dict of str to str
        The joint that plays each of :data:`ROLES`.
    to_forward_left_up : ndarray, shape (3, 3)
        Turns a point in the sensor's axes into x forward, y left, z up (still at the sensor).
    range_m : tuple of float
        Nearest and farthest distance at which bodies are tracked.
    fov_deg : tuple of float
        Horizontal and vertical field of view of the depth camera.
    """

    name: str
    joints: tuple[str, ...]
    roles: dict[str, str]
    to_forward_left_up: np.ndarray
    range_m: tuple[float, float]
    fov_deg: tuple[float, float]

    def index(self, role: str) -> int:
        """The column of the joint that plays ``role``.

        Examples
        --------
        >>> JOINT_SETS["kinect_v2"].index("hand_r"), JOINT_SETS["azure_kinect"].index("hand_r")
        (11, 15)
        """
        return self.joints.index(self.roles[role])


_KINECT_ROLES = {
    "pelvis": "SpineBase",
    "chest": "SpineShoulder",
    "neck": "Neck",
    "head": "Head",
    "shoulder_l": "ShoulderLeft",
    "elbow_l": "ElbowLeft",
    "wrist_l": "WristLeft",
    "hand_l": "HandLeft",
    "shoulder_r": "ShoulderRight",
    "elbow_r": "ElbowRight",
    "wrist_r": "WristRight",
    "hand_r": "HandRight",
}
_AZURE_ROLES = {
    "pelvis": "PELVIS",
    "chest": "SPINE_CHEST",
    "neck": "NECK",
    "head": "HEAD",
    "shoulder_l": "SHOULDER_LEFT",
    "elbow_l": "ELBOW_LEFT",
    "wrist_l": "WRIST_LEFT",
    "hand_l": "HAND_LEFT",
    "shoulder_r": "SHOULDER_RIGHT",
    "elbow_r": "ELBOW_RIGHT",
    "wrist_r": "WRIST_RIGHT",
    "hand_r": "HAND_RIGHT",
}

JOINT_SETS = {
    # Kinect v2: depth 0.5-4.5 m, 70.6 x 60 deg (Kinect for Windows v2 hardware specifications;
    # Microsoft, "Kinect for Windows SDK 2.0 features", body tracking range 0.5-4.5 m).
    "kinect_v2": JointSet("kinect_v2", KINECT_V2_JOINTS, _KINECT_ROLES, _X_LEFT_Y_UP_Z_OUT, (0.5, 4.5), (70.6, 60.0)),
    # Azure Kinect NFOV unbinned depth mode: 0.5-3.86 m, 75 x 65 deg (Azure Kinect DK hardware
    # specifications, https://learn.microsoft.com/en-us/azure/kinect-dk/hardware-specification).
    "azure_kinect": JointSet(
        "azure_kinect", AZURE_KINECT_JOINTS, _AZURE_ROLES, _X_RIGHT_Y_DOWN_Z_OUT, (0.5, 3.86), (75.0, 65.0)
    ),
    # Orbbec Femto Bolt: the Azure Kinect's depth modes (NFOV unbinned 0.5-3.86 m, 75 x 65 deg,
    # Orbbec, "Femto Bolt hardware specifications") and the same body tracking SDK.
    "orbbec_femto": JointSet(
        "orbbec_femto", AZURE_KINECT_JOINTS, _AZURE_ROLES, _X_RIGHT_Y_DOWN_Z_OUT, (0.5, 3.86), (75.0, 65.0)
    ),
}
"""Every supported body-tracking sensor by the name a protocol gives it (``robot.perception.sensors.sensor``)."""

__all__ = ["AZURE_KINECT_JOINTS", "JOINT_SETS", "KINECT_V2_JOINTS", "ROLES", "JointSet"]
