"""Areas of interest from the rendered geometry: where each target is on each frame of a clip.

Every visible geom of a target (a person's head, torso, arms, legs and shoes; the box) is
sampled on its surface, placed by MuJoCo's kinematics on each frame exactly as it is
rendered, and projected:

* screen clip: through the clip's own camera (:class:`study.stimuli.render.Cylindrical`,
  at the display's size, the pixels the eye tracker reports gaze in) to a bounding box per
  frame and target, clipped to the frame;
* VR clip: to the yaw and pitch of each point seen from the viewer's eyes, giving each
  person's yaw extent (and pitch extent) per time step, and the direction of their head.

These replace the schedule's simple boxes (:func:`study.schedule.project_to_screen`, a
0.5 m x 1.75 m rectangle per person) for labelling and for the simulated participants: a
raised waving hand or a pointing arm is part of the person. Occlusion is not modelled (in
both clips people stand far enough apart in angle that bodies never overlap, except while
one walks in or out past another).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from study.stimuli.scene import StimulusScene

CHUNK_FRAMES = 256
"""Frames projected at once (bounds the memory of the point clouds)."""

_INVISIBLE = ("speech", "speech_tail")


def _directions() -> np.ndarray:
    """26 unit directions: the faces, edges and corners of a cube, normalised."""
    grid = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)])
    return grid / np.linalg.norm(grid, axis=1, keepdims=True)


def surface_points(kind: str, size: np.ndarray) -> np.ndarray:
    """Points on the surface of one geom, in its own frame, shape (n, 3).

    Spheres and ellipsoids: 26 points, including the extremes along each axis; capsules and
    cylinders: the same around both ends of the axis (z); boxes: the 8 corners and the 6
    face centres.

    Examples
    --------
    >>> surface_points("box", np.array([1.0, 2.0, 3.0])).max(axis=0).tolist()
    [1.0, 2.0, 3.0]
    >>> bool(np.allclose(np.linalg.norm(surface_points("sphere", np.array([0.5, 0, 0])), axis=1), 0.5))
    True
    """
    d = _directions()
    if kind == "sphere":
        return d * size[0]
    if kind == "ellipsoid":
        return d * size[:3]
    if kind in ("capsule", "cylinder"):
        r, h = size[0], size[1]
        ring = d * np.array([r, r, r if kind == "capsule" else 0.0])
        return np.concatenate([ring + [0.0, 0.0, h], ring - [0.0, 0.0, h]])
    if kind == "box":
        corners = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        faces = np.concatenate([np.eye(3), -np.eye(3)])
        return np.concatenate([corners, faces]) * size[:3]
    raise ValueError(f"no surface points for geom type {kind}")


def _target_geoms(scene: StimulusScene, targets: tuple[str, ...]) -> list[np.ndarray]:
    """The ids of every visible geom of each target (a person's figure, or the box)."""
    model = scene.model
    mujoco = scene._mujoco
    out = []
    for target in targets:
        ids = []
        for g in range(model.ngeom):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if target == "box":
                keep = name == "box"
            else:
                keep = name.startswith(f"{target}/") and name.split("/", 1)[1] not in _INVISIBLE
            if keep:
                ids.append(g)
        if not ids:
            raise ValueError(f"the stimulus scene has no geoms for target {target}")
        out.append(np.array(ids, dtype=int))
    return out


class _PointCloud:
    """Every target's surface points, placed frame by frame (padded to one count per geom)."""

    def __init__(self, scene: StimulusScene, targets: tuple[str, ...]) -> None:
        model = scene.model
        names = {2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box"}
        self.scene = scene
        self.groups = _target_geoms(scene, targets)
        self.geoms = np.concatenate(self.groups)
        local = [surface_points(names[int(model.geom_type[g])], model.geom_size[g]) for g in self.geoms]
        width = max(len(p) for p in local)
        # Pad by repeating a geom's own first point: the extremes do not change.
        self.local = np.stack([np.concatenate([p, np.repeat(p[:1], width - len(p), axis=0)]) for p in local])
        self.owner = np.repeat(np.arange(len(targets)), [len(g) for g in self.groups])

    def world(self, frames: range) -> np.ndarray:
        """Points in world coordinates, shape (len(frames), n_geoms, n_points, 3).

        The geoms' centres of the same frames are kept in :attr:`centres` (len(frames), n_geoms, 3).
        """
        data = self.scene.data
        pos = np.empty((len(frames), len(self.geoms), 3))
        mat = np.empty((len(frames), len(self.geoms), 3, 3))
        for i, frame in enumerate(frames):
            self.scene.pose(frame)
            pos[i] = data.geom_xpos[self.geoms]
            mat[i] = data.geom_xmat[self.geoms].reshape(-1, 3, 3)
        self.centres = pos
        return pos[:, :, None, :] + np.einsum("fgij,gpj->fgpi", mat, self.local)

    def reduce(self, values: np.ndarray, how) -> np.ndarray:
        """Per frame and target: ``how`` (np.min or np.max) of ``values`` (frames, geoms, points)."""
        per_geom = how(values, axis=2)
        return np.stack([how(per_geom[:, self.owner == k], axis=1) for k in range(len(self.groups))], axis=1)


def screen_aois(scene: StimulusScene, targets: tuple[str, ...], projection, present: np.ndarray) -> np.ndarray:
    """Each target's bounding box on each frame of the screen clip, in the projection's pixels.

    Parameters
    ----------
    scene : StimulusScene
    targets : tuple of str
        The schedule's targets (persons and ``box``).
    projection : study.stimuli.render.Cylindrical
        The clip's camera at the display's size.
    present : ndarray of bool, shape (n_frames, n_targets)
        Who is in the scene (from the schedule); an absent target's box is all zeros.

    Returns
    -------
    ndarray of float64, shape (n_frames, n_targets, 4)
        ``x_min, y_min, x_max, y_max`` (origin top left), clipped to the frame; a target wholly
        outside the frame (walking in) has an empty box (all zeros), as in the schedule.
    """
    cloud = _PointCloud(scene, targets)
    n_frames = scene.n_frames
    boxes = np.zeros((n_frames, len(targets), 4))
    width, height = projection.width_px, projection.height_px
    for start in range(0, n_frames, CHUNK_FRAMES):
        frames = range(start, min(start + CHUNK_FRAMES, n_frames))
        x, y = projection.project(cloud.world(frames), scene.eye_m)
        box = np.stack(
            [cloud.reduce(x, np.min), cloud.reduce(y, np.min), cloud.reduce(x, np.max), cloud.reduce(y, np.max)], -1
        )
        box[..., 0::2] = np.clip(box[..., 0::2], 0, width)
        box[..., 1::2] = np.clip(box[..., 1::2], 0, height)
        boxes[start : start + len(frames)] = box
    empty = (boxes[..., 2] <= boxes[..., 0]) | (boxes[..., 3] <= boxes[..., 1]) | ~present
    boxes[empty] = 0.0
    return boxes


def vr_aois(scene: StimulusScene, targets: tuple[str, ...], present: np.ndarray) -> dict[str, np.ndarray]:
    """Each person's direction and angular extent on each time step of the VR clip.

    Angles are the headset's (:mod:`study.ingest.headset`): yaw positive to the viewer's
    right, pitch positive looking down, both in degrees from the viewer's eyes.

    Returns
    -------
    dict of ndarray, each (n_frames, n_targets)
        ``angle_deg``, ``pitch_deg`` (the yaw and pitch of the head's centre, where people look at a person),
        ``yaw_min_deg``, ``yaw_max_deg``, ``pitch_min_deg``, ``pitch_max_deg``; NaN when absent (the stage
        writes the schedule's angle of an absent person's place as ``angle_deg``).
    """
    cloud = _PointCloud(scene, targets)
    heads = np.array([cloud.geoms.tolist().index(scene.model.geom(f"{t}/skull").id) for t in targets])
    n_frames = scene.n_frames
    out = {k: np.full((n_frames, len(targets)), np.nan) for k in _VR_COLUMNS}
    for start in range(0, n_frames, CHUNK_FRAMES):
        frames = range(start, min(start + CHUNK_FRAMES, n_frames))
        points = cloud.world(frames) - scene.eye_m
        yaw = np.degrees(np.arctan2(-points[..., 1], points[..., 0]))
        pitch = np.degrees(np.arctan2(-points[..., 2], np.hypot(points[..., 0], points[..., 1])))
        rows = slice(start, start + len(frames))
        out["yaw_min_deg"][rows] = cloud.reduce(yaw, np.min)
        out["yaw_max_deg"][rows] = cloud.reduce(yaw, np.max)
        out["pitch_min_deg"][rows] = cloud.reduce(pitch, np.min)
        out["pitch_max_deg"][rows] = cloud.reduce(pitch, np.max)
        head = cloud.centres[:, heads] - scene.eye_m
        out["angle_deg"][rows] = np.degrees(np.arctan2(-head[..., 1], head[..., 0]))
        out["pitch_deg"][rows] = np.degrees(np.arctan2(-head[..., 2], np.hypot(head[..., 0], head[..., 1])))
    for values in out.values():
        values[~present] = np.nan
    return out


_VR_COLUMNS = ("angle_deg", "pitch_deg", "yaw_min_deg", "yaw_max_deg", "pitch_min_deg", "pitch_max_deg")
SCREEN_AOI_COLUMNS = ("frame", "time_s", "target", "present", "x_min_px", "y_min_px", "x_max_px", "y_max_px")
"""Columns of the screen clip's ``aois.csv`` (the same as an imported AOI file's, plus time and presence)."""
VR_AOI_COLUMNS = ("frame", "time_s", "target", "present", *_VR_COLUMNS[:2], "distance_m", *_VR_COLUMNS[2:])
"""Columns of the VR clip's ``aois.csv``."""


def aoi_table(
    targets: tuple[str, ...], rate_hz: float, present: np.ndarray, values: dict[str, np.ndarray]
) -> pd.DataFrame:
    """One row per frame and target (frame-major), the columns of ``values`` flattened beside them."""
    n_frames = present.shape[0]
    frame = np.repeat(np.arange(n_frames), len(targets))
    table = {
        "frame": frame,
        "time_s": frame / rate_hz,
        "target": np.tile(np.asarray(targets, dtype=object), n_frames),
        "present": present.reshape(-1),
    }
    for name, column in values.items():
        table[name] = np.asarray(column).reshape(-1)
    return pd.DataFrame(table)
