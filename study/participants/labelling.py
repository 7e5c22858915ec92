"""Gaze labelling: which target each frame looks at (paper section 3.2), and the oracle ceiling.

Screen experiment: a frame looks at a target when its gaze point lies within
``margin_px`` of the target's on-screen box on that frame ("by defining
limitations for the x and y values"); the boxes move with the people. VR: a
time step looks at the present person whose angle is nearest the head yaw, if
within ``tolerance_deg`` ("based on the amount of rotation angle of the VR
glasses"); with an eye-tracked headset, the person nearest the gaze in yaw and
pitch (:func:`label_vr_gaze`). Frames that look at no target are noise and excluded, as in the
paper; so are frames without gaze (blinks, missing or off-screen samples only).
"""

from __future__ import annotations

import numpy as np

from study.ingest import wrap_deg
from study.schedule.targets import TargetTracks

EXCLUDED = -1
"""Label of an excluded frame (no gaze, or noise) in ``labels.npy``."""


def label_screen_frames(x_px: np.ndarray, y_px: np.ndarray, tracks: TargetTracks, margin_px: float) -> np.ndarray:
    """The target each frame's gaze point looks at, by x/y limits around the targets' boxes.

    Parameters
    ----------
    x_px, y_px : ndarray, shape (n_frames,)
        The frame's gaze point (NaN when the frame has no valid sample).
    tracks : TargetTracks
        The targets' on-screen boxes per frame.
    margin_px : float
        How far outside a box a gaze point still looks at it.

    Returns
    -------
    ndarray of int8, shape (n_frames,)
        Target index, or :data:`EXCLUDED` (no gaze, or no box hit: noise).
        A person outside the frame (present, but with an empty box) is never hit.
        When the widened boxes of two targets both hold the point, the target
        whose own box is nearer wins (then the nearer box centre).

    Examples
    --------
    A person's box moves right by 100 px between two frames; the same gaze point
    hits it on the first frame only (hand-computed):

    >>> import numpy as np
    >>> box = np.array([[[100.0, 100, 200, 300]], [[200.0, 100, 300, 300]]])
    >>> tracks = TargetTracks(("person_1",), np.ones((2, 1), bool), np.zeros((2, 1)), np.ones((2, 1)), box)
    >>> label_screen_frames(np.array([150.0, 150.0]), np.array([200.0, 200.0]), tracks, 20.0).tolist()
    [0, -1]
    """
    if tracks.box_px is None:
        raise ValueError("screen labelling needs on-screen boxes")
    x = np.asarray(x_px, dtype=np.float64)[:, None]
    y = np.asarray(y_px, dtype=np.float64)[:, None]
    box = tracks.box_px
    dx = np.maximum.reduce([box[..., 0] - x, np.zeros_like(box[..., 0]), x - box[..., 2]])
    dy = np.maximum.reduce([box[..., 1] - y, np.zeros_like(box[..., 1]), y - box[..., 3]])
    outside = np.hypot(dx, dy)  # 0 inside the box
    with np.errstate(invalid="ignore"):
        hit = tracks.visible & (dx <= margin_px) & (dy <= margin_px)
    centre = tracks.center_px
    to_centre = np.hypot(centre[..., 0] - x, centre[..., 1] - y)
    score = np.where(hit, outside * 1e6 + to_centre, np.inf)
    best = np.argmin(score, axis=1)
    found = np.isfinite(score[np.arange(len(best)), best])
    return np.where(found, best, EXCLUDED).astype(np.int8)


def label_vr_steps(yaw_deg: np.ndarray, tracks: TargetTracks, tolerance_deg: float) -> np.ndarray:
    """The person each time step's head yaw points at: the nearest present one within a tolerance.

    Nearest by the yaw of the person's head, or, where the tracks carry the rendered figures'
    yaw extents (the stimuli stage's areas of interest), by the yaw's distance from the figure
    (0 within it, so looking at a pointing arm looks at its person).

    Parameters
    ----------
    yaw_deg : ndarray, shape (n_steps,)
        Head yaw per time step (NaN when missing), in the schedule's angle convention.
    tracks : TargetTracks
        The people's angles per time step.
    tolerance_deg : float

    Returns
    -------
    ndarray of int8, shape (n_steps,)
        Person index, or :data:`EXCLUDED`.

    Examples
    --------
    >>> import numpy as np
    >>> angles = np.array([[-45.0, 0.0, 45.0]] * 3)
    >>> tracks = TargetTracks(("p1", "p2", "p3"), np.ones((3, 3), bool), angles, np.ones((3, 3)), None)
    >>> label_vr_steps(np.array([-40.0, 22.0, 179.0]), tracks, 20.0).tolist()
    [0, -1, -1]
    """
    yaw = np.asarray(yaw_deg, dtype=np.float64)[:, None]
    with np.errstate(invalid="ignore"):
        to_head = np.abs(wrap_deg(tracks.angle_deg - yaw))
        off = to_head
        if tracks.extent_deg is not None:
            # Inside a figure's rendered yaw extent the offset is 0; ties go to the nearer head.
            below = wrap_deg(tracks.extent_deg[..., 0] - yaw)
            above = wrap_deg(yaw - tracks.extent_deg[..., 2])
            off = np.maximum(np.maximum(below, above), 0.0) + 1e-6 * to_head
        off = np.where(tracks.visible & np.isfinite(off), off, np.inf)
    best = np.argmin(off, axis=1)
    nearest = off[np.arange(len(best)), best]
    return np.where(nearest <= tolerance_deg, best, EXCLUDED).astype(np.int8)


def label_vr_gaze(yaw_deg: np.ndarray, pitch_deg: np.ndarray, tracks: TargetTracks, tolerance_deg: float) -> np.ndarray:
    """The person each time step's gaze in the world points at, in two dimensions (yaw and pitch).

    For an eye-tracked headset (:mod:`study.ingest.eyegaze`). A gaze direction's offset from a
    person is the angular distance ``hypot(yaw offset, pitch offset)`` to the figure's rendered
    extent (0 inside it) where the tracks carry the clip's areas of interest; else to the head's
    yaw and pitch (``pitch_deg`` of the tracks), or, for tracks without pitch (the schedule's own),
    the yaw offset alone. The nearest visible person within ``tolerance_deg`` is looked at.

    Parameters
    ----------
    yaw_deg, pitch_deg : ndarray, shape (n_steps,)
        Gaze yaw (positive right) and pitch (positive down) per step; NaN without gaze.
    tracks : TargetTracks
    tolerance_deg : float
        The largest angular distance from a person that still looks at them.

    Returns
    -------
    ndarray of int8, shape (n_steps,)
        The looked-at person's index per step; :data:`EXCLUDED` where nobody is within the tolerance.

    Examples
    --------
    Two figures side by side, 10 deg wide and from 5 deg above to 40 deg below the horizon; a
    gaze at the floor below the first (pitch 60 deg down) looks at nobody, though its yaw is
    inside the figure (hand-computed: 20 deg below the figure's feet):

    >>> extent = np.array([[[-25.0, -5.0, -15.0, 40.0], [15.0, -5.0, 25.0, 40.0]]] * 3)
    >>> angles = np.array([[-20.0, 20.0]] * 3)
    >>> tracks = TargetTracks(("a", "b"), np.ones((3, 2), bool), angles, np.ones((3, 2)), None, extent)
    >>> label_vr_gaze(np.array([-20.0, 18.0, -20.0]), np.array([0.0, 10.0, 60.0]), tracks, 10.0).tolist()
    [0, 1, -1]
    """
    yaw = np.asarray(yaw_deg, dtype=np.float64)[:, None]
    pitch = np.asarray(pitch_deg, dtype=np.float64)[:, None]
    with np.errstate(invalid="ignore"):
        to_head = np.abs(wrap_deg(tracks.angle_deg - yaw))
        if tracks.extent_deg is not None:
            extent = tracks.extent_deg
            off_yaw = np.maximum(np.maximum(wrap_deg(extent[..., 0] - yaw), wrap_deg(yaw - extent[..., 2])), 0.0)
            off_pitch = np.maximum(np.maximum(extent[..., 1] - pitch, pitch - extent[..., 3]), 0.0)
            off = np.hypot(off_yaw, off_pitch) + 1e-6 * to_head
        elif tracks.pitch_deg is not None:
            off = np.hypot(to_head, tracks.pitch_deg - pitch)
        else:
            off = to_head + 0.0 * pitch  # (a NaN pitch, no gaze, stays NaN)
        off = np.where(tracks.visible & np.isfinite(off), off, np.inf)
    best = np.argmin(off, axis=1)
    nearest = off[np.arange(len(best)), best]
    return np.where(nearest <= tolerance_deg, best, EXCLUDED).astype(np.int8)


def majority_labels(labels: np.ndarray, n_classes: int) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the most frequent label among participants (ties: the lowest index) and its count.

    ``labels`` is (participants x frames) with :data:`EXCLUDED` for excluded
    frames; a frame nobody kept has majority :data:`EXCLUDED` and count 0.
    """
    labels = np.asarray(labels)
    counts = np.zeros((labels.shape[1], n_classes), dtype=np.int64)
    for k in range(n_classes):
        counts[:, k] = (labels == k).sum(axis=0)
    majority = counts.argmax(axis=1)
    top = counts.max(axis=1)
    return np.where(top > 0, majority, EXCLUDED), top


def oracle_ceiling(labels: np.ndarray, n_classes: int) -> float:
    """Share of kept (participant, frame) samples whose label is the frame's majority label.

    No predictor that sees only the stimulus can beat it on the same samples:
    every participant sees the same frame, so the best single answer per frame
    is its majority label. It is the agreement level of a participant group.

    Examples
    --------
    Three participants, two frames (hand-computed): frame 0 has labels 1, 1, 2
    (majority 1, agreed by 2), frame 1 has 0, excluded, 0 (agreed by 2 of 2):
    (2 + 2) / 5 = 0.8.

    >>> import numpy as np
    >>> oracle_ceiling(np.array([[1, 0], [1, -1], [2, 0]]), 3)
    0.8
    """
    _, top = majority_labels(labels, n_classes)
    kept = int((np.asarray(labels) >= 0).sum())
    return float(top.sum() / kept) if kept else float("nan")
