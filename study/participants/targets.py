"""Where each target is on each frame, as arrays (from a schedule's positions table)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.errors import DataError
from study.schedule.model import Schedule

_BOX_COLUMNS = ("x_min_px", "y_min_px", "x_max_px", "y_max_px")


@dataclass(frozen=True)
class TargetTracks:
    """Per frame and target: presence, angle, distance and (screen) on-screen box.

    Attributes
    ----------
    target_names : tuple of str
    present : ndarray of bool, shape (n_frames, n_targets)
    angle_deg : ndarray of float64, shape (n_frames, n_targets)
    distance_m : ndarray of float64, shape (n_frames, n_targets)
    box_px : ndarray of float64, shape (n_frames, n_targets, 4) or None
        ``x_min, y_min, x_max, y_max`` (origin top left); None in VR.
    """

    target_names: tuple[str, ...]
    present: np.ndarray
    angle_deg: np.ndarray
    distance_m: np.ndarray
    box_px: np.ndarray | None

    @property
    def visible(self) -> np.ndarray:
        """Present and, on the screen, inside the frame (a person walking in from outside has an empty box).

        Only a visible target can be looked at, by a simulated participant or by the labelling.
        """
        if self.box_px is None:
            return self.present
        return self.present & (self.box_px[..., 2] > self.box_px[..., 0]) & (self.box_px[..., 3] > self.box_px[..., 1])

    @property
    def n_frames(self) -> int:
        return int(self.present.shape[0])

    @property
    def n_targets(self) -> int:
        return len(self.target_names)

    @property
    def center_px(self) -> np.ndarray:
        """Box centres, shape (n_frames, n_targets, 2)."""
        if self.box_px is None:
            raise ValueError("a VR schedule has no on-screen boxes")
        return np.stack(
            [(self.box_px[..., 0] + self.box_px[..., 2]) / 2, (self.box_px[..., 1] + self.box_px[..., 3]) / 2], axis=-1
        )

    @property
    def half_size_px(self) -> np.ndarray:
        """Box half widths and heights, shape (n_frames, n_targets, 2)."""
        if self.box_px is None:
            raise ValueError("a VR schedule has no on-screen boxes")
        return np.stack(
            [(self.box_px[..., 2] - self.box_px[..., 0]) / 2, (self.box_px[..., 3] - self.box_px[..., 1]) / 2], axis=-1
        )


def target_tracks(schedule: Schedule) -> TargetTracks:
    """Pivot ``schedule.positions`` into per-frame arrays, checking it covers every frame and target.

    Raises
    ------
    DataError
        If a frame or target is missing, or the screen boxes are absent.
    """
    positions = schedule.positions
    names = tuple(schedule.target_names)
    n_frames = schedule.n_frames
    screen = schedule.experiment == "screen"
    needed = {"frame", "target", "present", "angle_deg", "distance_m", *(_BOX_COLUMNS if screen else ())}
    missing = sorted(needed - set(positions.columns))
    if missing:
        raise DataError(f"positions.csv: missing columns {', '.join(missing)}")
    index = {name: k for k, name in enumerate(names)}
    target = positions["target"].map(index)
    if target.isna().any():
        unknown = sorted(set(positions.loc[target.isna(), "target"].astype(str)))
        raise DataError(f"positions.csv: unknown targets {', '.join(unknown)} (schedule targets: {', '.join(names)})")
    frame = positions["frame"].to_numpy(dtype=np.int64)
    k = target.to_numpy(dtype=np.int64)
    if len(positions) != n_frames * len(names) or frame.min(initial=0) < 0 or frame.max(initial=-1) >= n_frames:
        raise DataError(
            f"positions.csv: expected one row per frame and target ({n_frames} x {len(names)}), "
            f"got {len(positions)} rows"
        )
    seen = np.zeros((n_frames, len(names)), dtype=bool)
    seen[frame, k] = True
    if not seen.all():
        f, t = np.argwhere(~seen)[0]
        raise DataError(f"positions.csv: no row for frame {f}, target {names[t]}")

    def grid(column: str, dtype: type = np.float64) -> np.ndarray:
        out = np.empty((n_frames, len(names)), dtype=dtype)
        out[frame, k] = positions[column].to_numpy(dtype=dtype)
        return out

    present = np.zeros((n_frames, len(names)), dtype=bool)
    present[frame, k] = positions["present"].astype(str).str.lower().isin(("true", "1", "1.0")).to_numpy()
    box = np.stack([grid(c) for c in _BOX_COLUMNS], axis=-1) if screen else None
    return TargetTracks(names, present, grid("angle_deg"), grid("distance_m"), box)


AOI_COLUMNS = ("frame", "target", *_BOX_COLUMNS)
"""Columns of an imported AOI file (``experiments.screen.ingest.aois``; docs/formats.md)."""


def imported_tracks(path: Path, tracks: TargetTracks) -> TargetTracks:
    """The schedule's tracks with their boxes replaced by an imported AOI file's (for labelling).

    Parameters
    ----------
    path : Path
        A CSV with :data:`AOI_COLUMNS`: one row per frame (0-based stimulus frame) and target that
        is on the screen, its box in gaze pixels (origin top left). A target without a row on a frame
        is not on the screen then (it cannot be looked at); a frame may have no row at all.
    tracks : TargetTracks
        The schedule's tracks: their target names and frame count are what the file must match.

    Returns
    -------
    TargetTracks
        ``present`` and ``box_px`` from the file; angles and distances from ``tracks``.

    Raises
    ------
    DataError
        Naming the file (and line): missing columns, a target the schedule does not have, a frame
        outside the stimulus, a last frame that is not the stimulus's last, a repeated frame and
        target, a non-numeric coordinate or a box whose maximum lies below its minimum.
    """
    from study.ingest.headset import read_text_table

    table = read_text_table(path, "AOI CSV file")
    table.columns = [str(c).strip() for c in table.columns]
    missing = [c for c in AOI_COLUMNS if c not in table.columns]
    if missing:
        raise DataError(f"{path}:1: missing column {', '.join(missing)} (an AOI file has {', '.join(AOI_COLUMNS)})")
    if len(table) == 0:
        raise DataError(f"{path}: no AOI rows")
    line = np.arange(len(table)) + 2  # the header is line 1
    index = {name: k for k, name in enumerate(tracks.target_names)}
    names = table["target"].str.strip()
    target = names.map(index)
    if target.isna().any():
        bad = int(np.flatnonzero(target.isna().to_numpy())[0])
        raise DataError(
            f"{path}:{line[bad]}: target {names.iloc[bad]!r} is not one of the stimulus's targets "
            f"({', '.join(tracks.target_names)})"
        )
    numbers = {}
    for column in ("frame", *_BOX_COLUMNS):
        values = pd.to_numeric(table[column].str.strip(), errors="coerce").to_numpy(np.float64)
        if not np.isfinite(values).all():
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise DataError(f"{path}:{line[bad]}: {column} is not a number: {table[column].iloc[bad]!r}")
        numbers[column] = values
    frame = numbers["frame"]
    n_frames = tracks.n_frames
    wrong = (frame != np.round(frame)) | (frame < 0) | (frame >= n_frames)
    if wrong.any():
        bad = int(np.flatnonzero(wrong)[0])
        raise DataError(
            f"{path}:{line[bad]}: frame {table['frame'].iloc[bad]} is not a frame of the stimulus (0 to {n_frames - 1})"
        )
    if int(frame.max()) != n_frames - 1:
        raise DataError(
            f"{path}: the AOIs end at frame {int(frame.max())}, the stimulus at frame {n_frames - 1} "
            f"({n_frames} frames); the file is for another video or cut short"
        )
    frame = frame.astype(np.int64)
    k = target.to_numpy(np.int64)
    key = frame * len(index) + k
    repeated = pd.Series(key).duplicated().to_numpy()
    if repeated.any():
        bad = int(np.flatnonzero(repeated)[0])
        raise DataError(f"{path}:{line[bad]}: a second box for frame {frame[bad]}, target {names.iloc[bad]}")
    backwards = (numbers["x_max_px"] < numbers["x_min_px"]) | (numbers["y_max_px"] < numbers["y_min_px"])
    if backwards.any():
        bad = int(np.flatnonzero(backwards)[0])
        raise DataError(f"{path}:{line[bad]}: the box's maximum lies below its minimum")
    present = np.zeros((n_frames, len(index)), dtype=bool)
    present[frame, k] = True
    box = np.zeros((n_frames, len(index), 4))
    box[frame, k] = np.column_stack([numbers[c] for c in _BOX_COLUMNS])
    return TargetTracks(tracks.target_names, present, tracks.angle_deg, tracks.distance_m, box)
