"""Build the training windows of one experiment and window size (paper section 3.2).

Sliding windows of ``m`` frames with step 1 run over the stimulus timeline;
the window ending at frame ``e`` is labelled with where each participant
looked at frame ``e + 1`` (the paper labels "each sequence of frames with the
person ID/box of the next frame"). A participant's excluded frame removes that
participant's sample, never the window: the features depend only on the
stimulus.

Identical windows are stored once. Two windows are the same when they come
from the same social situation (of the labelled frame) and hold the same
feature values on every frame. Windows are compared exactly without being
materialised: each distinct frame gets an integer id, and a window is the
sequence of its frames' ids, a (n_windows x m) view over one integer vector.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from study.dataset.windows import WindowDataset
from study.errors import DataError, ProtocolError
from study.schedule.model import Schedule


def _frame_ids(frames: np.ndarray) -> np.ndarray:
    """An integer id per frame; equal ids exactly when the frames' feature vectors are equal."""
    # Compare the bytes of each row (-0.0 and 0.0 are unified first, so equal
    # numbers are equal bytes); NaN was refused before.
    rows = np.ascontiguousarray(frames + 0.0)
    as_bytes = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
    _, ids = np.unique(as_bytes, return_inverse=True)
    return ids.astype(np.int64).ravel()


def unique_windows(frames: np.ndarray, situation_of_window: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Deduplicate the sliding windows of ``frames`` by (situation, content).

    Parameters
    ----------
    frames : ndarray, shape (n_frames, n_features)
    situation_of_window : ndarray, shape (n_frames - window + 1,)
        The situation each window belongs to (that of its labelled frame).
    window : int

    Returns
    -------
    first : ndarray of int64, shape (n_unique,)
        Start frame of the first occurrence of each unique window, ascending.
    inverse : ndarray of int64, shape (n_frames - window + 1,)
        For each window start, the index of its unique window.
    """
    ids = _frame_ids(frames)
    keys = sliding_window_view(ids, window)  # a view: no copy per window
    table = np.column_stack([situation_of_window.astype(np.int64), keys])  # (n_windows, m + 1) integers
    _, first, inverse = np.unique(table, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    # Number unique windows in order of first occurrence, so the dataset reads like the timeline.
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order].astype(np.int64), rank[inverse].astype(np.int64)


def build_dataset(
    schedule: Schedule,
    labels: np.ndarray,
    window: int,
    participant_ids: Sequence[str],
) -> WindowDataset:
    """Unique training windows with per-label counts for one window size.

    Parameters
    ----------
    schedule : Schedule
        The stimulus: features (frames x persons x features) and situation ids.
    labels : ndarray of int8, shape (n_participants, n_frames)
        Target looked at per participant and frame, -1 where excluded.
    window : int
        Frames per window (m).
    participant_ids : sequence of str
        One per row of ``labels``.

    Returns
    -------
    WindowDataset
        Samples are (participant, labelled frame) pairs with a kept label,
        participant-major; each refers to the unique window that ends on the
        frame before its labelled frame.

    Raises
    ------
    ProtocolError
        If the window leaves no frame to label.
    DataError
        If labels and schedule disagree, features are not finite, or no sample is left.

    Examples
    --------
    >>> ds = build_dataset(schedule, labels, 24, ["P01", "P02"])  # doctest: +SKIP
    >>> windows = ds.windows(ds.sample_unique)  # one row per sample, (n_samples, 24, 28)  # doctest: +SKIP
    """
    labels = np.asarray(labels)
    frames = _checked_frames(schedule, labels, window, participant_ids)
    n_frames = len(frames)
    n_persons = schedule.features.shape[1]
    n_classes = len(schedule.target_names)

    # Window starting at frame s (s = 0 .. n_frames - window - 1) ends at s + m - 1
    # and is labelled by frame s + m; the last frame labels nothing after it.
    labelled = np.arange(window, n_frames)
    situation = np.asarray(schedule.situation, dtype=np.int32)
    first, inverse = unique_windows(frames[: n_frames - 1], situation[labelled], window)

    sample_labels = labels[:, labelled]  # (participants, n_windows), a copy of int8 only
    participant, column = np.nonzero(sample_labels >= 0)
    if len(participant) == 0:
        raise DataError(
            f"no samples: every {schedule.experiment} frame after the first {window} is excluded for every participant"
        )
    sample_unique = inverse[column]
    sample_label = sample_labels[participant, column].astype(np.int8)
    counts = np.bincount(sample_unique * n_classes + sample_label, minlength=len(first) * n_classes)
    counts = counts.reshape(len(first), n_classes)

    # Drop unique windows no sample refers to (all participants excluded there).
    used = counts.sum(axis=1) > 0
    remap = np.cumsum(used) - 1
    end_frame = first[used] + window - 1
    return WindowDataset(
        experiment=schedule.experiment,
        window=int(window),
        feature_names=tuple(schedule.feature_names),
        target_names=tuple(schedule.target_names),
        n_persons=int(n_persons),
        frames=frames,
        end_frame=end_frame.astype(np.int64),
        situation=situation[end_frame + 1].astype(np.int32),
        counts=counts[used].astype(np.int32),
        sample_unique=remap[sample_unique].astype(np.int32),
        sample_label=sample_label,
        sample_participant=participant.astype(np.int16),
        sample_frame=labelled[column].astype(np.int32),
        participant_ids=tuple(str(p) for p in participant_ids),
    )


def _checked_frames(schedule: Schedule, labels: np.ndarray, window: int, participant_ids: Sequence[str]) -> np.ndarray:
    """The schedule's features as (frames, persons x features) float32, once labels and window fit them."""
    features = np.asarray(schedule.features)
    n_frames, n_persons, n_features = features.shape
    if labels.ndim != 2 or labels.shape[1] != n_frames:
        raise DataError(
            f"labels.npy: shape {labels.shape} does not match the schedule's {n_frames} frames (participants x frames)"
        )
    if labels.shape[0] != len(participant_ids):
        raise DataError(f"labels.npy: {labels.shape[0]} rows but {len(participant_ids)} participant ids")
    n_classes = len(schedule.target_names)
    if labels.size and (labels.max() >= n_classes or labels.min() < -1):
        raise DataError(f"labels.npy: labels must lie in -1..{n_classes - 1} ({', '.join(schedule.target_names)})")
    if window >= n_frames:
        raise ProtocolError(
            f"window_sizes: a window of {window} frames leaves no frame to label in a {schedule.experiment} "
            f"schedule of {n_frames} frames"
        )
    frames = np.ascontiguousarray(features.reshape(n_frames, n_persons * n_features), dtype=np.float32)
    if not np.isfinite(frames).all():
        frame = int(np.argwhere(~np.isfinite(frames))[0, 0])
        raise DataError(f"features.npy: frame {frame} has a value that is not finite")
    return frames
