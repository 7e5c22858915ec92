"""The :class:`WindowDataset`: training windows stored as unique windows with label counts.

The network inputs depend only on the stimulus, not on who watched it: the
window ending at frame t is the same for all 15 participants, and inside a
situation it repeats while nothing moves. Storing each distinct window once,
with how many samples carry each label, is a lossless compression of the
sample set; :meth:`WindowDataset.expand` gives back one row per sample.

This is the contract between the dataset stage (which builds it) and the
train stage (which reads it).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


@dataclass(frozen=True)
class WindowDataset:
    """Unique training windows of one experiment and window size.

    Attributes
    ----------
    experiment : str
        The experiment of the schedule the windows come from (:attr:`study.schedule.Schedule.experiment`).
    window : int
        Frames per window (m).
    feature_names : tuple of str
        Per-person feature names; a frame has ``n_persons * len(feature_names)``
        values, person-major (person 1's features first).
    target_names : tuple of str
        Class labels, in the order of the columns of ``counts``.
    n_persons : int
    frames : ndarray of float32, shape (n_frames, n_persons * n_features)
        The schedule's features, flattened per frame, not normalised.
    end_frame : ndarray of int64, shape (n_unique,)
        The last frame of each unique window: the window is
        ``frames[end_frame - window + 1 : end_frame + 1]`` and its label is
        where participants looked at frame ``end_frame + 1``. For a window
        that recurs, the first occurrence.
    situation : ndarray of int32, shape (n_unique,)
        The social situation of the labelled frame (for grouped CV).
    counts : ndarray of int32, shape (n_unique, n_classes)
        How many samples of each label share this window.
    sample_unique : ndarray of int32, shape (n_samples,)
        For each sample (participant x labelled frame) its unique window.
    sample_label : ndarray of int8, shape (n_samples,)
    sample_participant : ndarray of int16, shape (n_samples,)
    sample_frame : ndarray of int32, shape (n_samples,)
        The labelled frame of each sample.
    participant_ids : tuple of str
        Names of the participants that ``sample_participant`` indexes.
    """

    experiment: str
    window: int
    feature_names: tuple[str, ...]
    target_names: tuple[str, ...]
    n_persons: int
    frames: np.ndarray
    end_frame: np.ndarray
    situation: np.ndarray
    counts: np.ndarray
    sample_unique: np.ndarray
    sample_label: np.ndarray
    sample_participant: np.ndarray
    sample_frame: np.ndarray
    participant_ids: tuple[str, ...]

    @property
    def n_unique(self) -> int:
        """Distinct windows stored (rows of ``counts``)."""
        return int(self.end_frame.shape[0])

    @property
    def n_samples(self) -> int:
        """Samples they stand for: one per participant and labelled frame."""
        return int(self.sample_label.shape[0])

    @property
    def n_classes(self) -> int:
        """Targets a window is labelled with (columns of ``counts``)."""
        return len(self.target_names)

    @property
    def compression_ratio(self) -> float:
        """Samples per stored window."""
        return self.n_samples / max(self.n_unique, 1)

    def windows(self, index: np.ndarray | slice | None = None) -> np.ndarray:
        """Windows as an array of shape (n, window, n_features_total): all, or those ``index`` selects.

        Only the windows asked for are copied out of :attr:`frames`.
        """
        return windows_ending_at(self.frames, self.window, self.end_frame if index is None else self.end_frame[index])

    def expand(self) -> tuple[np.ndarray, np.ndarray]:
        """One row per sample: ``(unique_index, label)``; windows are ``self.windows(unique_index)``."""
        return self.sample_unique, self.sample_label

    def save(self, path: Path) -> None:
        """Write the dataset to one ``.npz`` file: one array per field, named as the field."""
        arrays = {field.name: np.asarray(getattr(self, field.name)) for field in fields(self)}
        # numpy's stub checks ``**kwds`` against ``allow_pickle: bool`` too; every value here is an array.
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: Path) -> WindowDataset:
        """Read a dataset written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            return cls(
                experiment=str(data["experiment"]),
                window=int(data["window"]),
                feature_names=tuple(str(x) for x in data["feature_names"]),
                target_names=tuple(str(x) for x in data["target_names"]),
                n_persons=int(data["n_persons"]),
                frames=data["frames"],
                end_frame=data["end_frame"],
                situation=data["situation"],
                counts=data["counts"],
                sample_unique=data["sample_unique"],
                sample_label=data["sample_label"],
                sample_participant=data["sample_participant"],
                sample_frame=data["sample_frame"],
                participant_ids=tuple(str(x) for x in data["participant_ids"]),
            )


def windows_ending_at(frames: np.ndarray, window: int, end_frame: np.ndarray) -> np.ndarray:
    """The windows of ``window`` frames ending at each frame of ``end_frame``: shape (n, window, n_values).

    Parameters
    ----------
    frames : ndarray, shape (n_frames, n_values)
    window : int
    end_frame : ndarray of int, shape (n,)
        The last frame of each window (at least ``window - 1``).
    """
    view = sliding_window_view(frames, window, axis=0).transpose(0, 2, 1)  # (n_frames - m + 1, m, n_values)
    return view[end_frame - window + 1]


def load_datasets(folder: Path) -> dict[tuple[str, int], WindowDataset]:
    """Every dataset in a dataset stage folder, by (experiment, window)."""
    out = {}
    for path in sorted(folder.glob("*_w*.npz")):
        dataset = WindowDataset.load(path)
        out[(dataset.experiment, dataset.window)] = dataset
    return out
