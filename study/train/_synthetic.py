"""Synthetic :class:`~study.dataset.WindowDataset` objects for tests and benchmarks.

A small stand-in for the schedule, participants and dataset stages: scenes in
the paper's layouts (screen: 4 people and a box, 24 fps, 5-s scenarios with
walking entries and exits; VR: 3 people, 0.04-s steps, 5-s situations with
moving people), participants who fixate targets by a known salience rule, and
the unique-window compression of the sample set. Nothing here is part of the
pipeline; the real data come from ``study.dataset``.
"""

from __future__ import annotations

import numpy as np

from study.dataset import WindowDataset
from study.schedule.model import SCREEN_FEATURES, SCREEN_TARGETS, VR_FEATURES, VR_TARGETS

_SCREEN_ANGLES = np.array([-60.0, -30.0, 30.0, 60.0])
_VR_ANGLES = np.array([-45.0, 0.0, 45.0])
_NEAR_M, _FAR_M = 1.5, 3.0


def _screen_frames(n_situations: int, situation_frames: int, rng: np.random.Generator):
    n_p, names = 4, SCREEN_FEATURES
    col = {name: i for i, name in enumerate(names)}
    frames = np.zeros((n_situations * situation_frames, n_p, len(names)), dtype=np.float32)
    frames[:, :, col["angle_deg"]] = _SCREEN_ANGLES
    situation = np.repeat(np.arange(n_situations, dtype=np.int32), situation_frames)
    present = np.zeros(n_p, dtype=bool)
    present[rng.choice(n_p, 3, replace=False)] = True
    for s in range(n_situations):
        block = frames[s * situation_frames : (s + 1) * situation_frames]
        before = present.copy()
        if s % 2 == 1:  # entries and exits at 5 + 10 n s
            if present.sum() <= 2 or (present.sum() < 4 and rng.random() < 0.5):
                who = rng.choice(np.flatnonzero(~present))
                present[who] = True
            else:
                who = rng.choice(np.flatnonzero(present))
                present[who] = False
        else:
            who = None
        distance = np.where(rng.random(n_p) < 0.5, _NEAR_M, _FAR_M)
        cues = rng.random((n_p, 3)) < 0.5  # waving, pointing, talking
        for p in range(n_p):
            if present[p] or (who == p and before[p]):
                block[:, p, col["presence"]] = 1.0
                block[:, p, col["distance_m"]] = distance[p]
                block[:, p, col["waving"]] = cues[p, 0]
                block[:, p, col["pointing"]] = cues[p, 1]
                block[:, p, col["talking"]] = cues[p, 2]
        if who is not None:
            fast = rng.random() < 0.5
            walk = min(situation_frames, 24 if fast else 48)
            edge = np.sign(_SCREEN_ANGLES[who]) * 90.0
            t = np.linspace(0.0, 1.0, walk, dtype=np.float32)
            if present[who]:  # entering: from the edge of the scene to the slot
                block[:walk, who, col["angle_deg"]] = edge + (_SCREEN_ANGLES[who] - edge) * t
                block[:walk, who, col["distance_m"]] = _FAR_M + (distance[who] - _FAR_M) * t
                block[:walk, who, col["movement"]] = 2 if fast else 1
            else:  # leaving: walk out, then absent
                block[:walk, who, col["angle_deg"]] = _SCREEN_ANGLES[who] + (edge - _SCREEN_ANGLES[who]) * t
                block[:walk, who, col["movement"]] = 4 if fast else 3
                block[walk:, who, :] = 0.0
                block[walk:, who, col["angle_deg"]] = _SCREEN_ANGLES[who]
    salience = np.full((len(frames), n_p + 1), -np.inf, dtype=np.float64)
    f = frames.astype(np.float64)
    person = (
        2.2 * f[:, :, col["talking"]]
        + 1.6 * f[:, :, col["waving"]]
        + 0.6 * f[:, :, col["pointing"]]
        + 1.8 * (f[:, :, col["movement"]] > 0)
        + 0.6 * (f[:, :, col["distance_m"]] <= _NEAR_M)
        + 0.5 * (1 - np.abs(f[:, :, col["angle_deg"]]) / 90.0)
    )
    salience[:, :n_p] = np.where(f[:, :, col["presence"]] > 0, person, -np.inf)
    salience[:, n_p] = -0.6 + 1.0 * (f[:, :, col["pointing"]] * f[:, :, col["presence"]]).sum(axis=1)
    return frames, situation, salience, names, SCREEN_TARGETS


def _vr_frames(n_situations: int, situation_frames: int, rng: np.random.Generator):
    n_p, names = 3, VR_FEATURES
    col = {name: i for i, name in enumerate(names)}
    frames = np.zeros((n_situations * situation_frames, n_p, len(names)), dtype=np.float32)
    frames[:, :, col["angle_deg"]] = _VR_ANGLES
    situation = np.repeat(np.arange(n_situations, dtype=np.int32), situation_frames)
    t = np.linspace(0.0, 1.0, situation_frames, dtype=np.float32)
    for s in range(n_situations):
        block = frames[s * situation_frames : (s + 1) * situation_frames]
        present = rng.permutation(np.array([True, True, rng.random() < 0.4]))
        for p in np.flatnonzero(present):
            character = int(rng.integers(1, 9))
            distance = _NEAR_M if rng.random() < 0.5 else _FAR_M
            block[:, p, col["presence"]] = 1.0
            block[:, p, col["characteristic"]] = character
            block[:, p, col["talking"]] = rng.random() < 0.5
            block[:, p, col["distance_m"]] = distance
            if character == 2:  # moving left or right
                block[:, p, col["angle_deg"]] = _VR_ANGLES[p] + 10.0 * t * rng.choice([-1.0, 1.0])
            elif character == 3:  # moving forward
                block[:, p, col["distance_m"]] = distance - 0.75 * t
            elif character == 7:  # entering
                block[:, p, col["distance_m"]] = 4.0 + (distance - 4.0) * t
            elif character == 8:  # pointing at another present person
                others = [q for q in np.flatnonzero(present) if q != p]
                if others:
                    block[:, rng.choice(others), col["pointed_at_by"]] += 1.0
    f = frames.astype(np.float64)
    char = f[:, :, col["characteristic"]]
    person = (
        2.2 * f[:, :, col["talking"]]
        + 1.6 * (char == 4)
        + 1.8 * np.isin(char, (2, 3, 7))
        + 1.2 * (char == 6)
        + 0.3 * (char == 5)
        + 0.6 * (char == 8)
        + 1.0 * f[:, :, col["pointed_at_by"]]
        + 0.6 * (f[:, :, col["distance_m"]] <= _NEAR_M)
        + 0.5 * (1 - np.abs(f[:, :, col["angle_deg"]]) / 90.0)
    )
    salience = np.where(f[:, :, col["presence"]] > 0, person, -np.inf)
    return frames, situation, salience, names, VR_TARGETS


def _looks(salience: np.ndarray, n_participants: int, fixation_frames: float, temperature: float, noise: float,
           rng: np.random.Generator) -> np.ndarray:
    """Each participant's target per frame: fixations of gamma-distributed length, chosen by softmax salience."""
    n_frames, n_targets = salience.shape
    logits = salience / temperature
    probs = np.exp(logits - logits.max(axis=1, keepdims=True))
    probs /= probs.sum(axis=1, keepdims=True)
    cumulative = probs.cumsum(axis=1)
    labels = np.empty((n_participants, n_frames), dtype=np.int8)
    for p in range(n_participants):
        t = 0
        while t < n_frames:
            length = max(1, int(round(rng.gamma(3.0, fixation_frames / 3.0))))
            target = int(np.searchsorted(cumulative[t], rng.random() * cumulative[t, -1]))
            target = min(target, n_targets - 1)
            labels[p, t : t + length] = -1 if rng.random() < noise else target
            t += length
        # A look at someone who has left is not a look at a target.
        gone = ~np.isfinite(salience[np.arange(n_frames), np.clip(labels[p], 0, None)])
        labels[p, gone] = -1
    return labels


def windows_from_samples(
    experiment: str,
    window: int,
    frames: np.ndarray,
    situation: np.ndarray,
    labels: np.ndarray,
    feature_names: tuple[str, ...],
    target_names: tuple[str, ...],
) -> WindowDataset:
    """Compress one row per (participant, frame) into unique windows with label counts.

    The window ending at frame ``t`` is labelled with where each participant
    looked at frame ``t + 1``; windows are unique per (situation, content).
    """
    n_frames, n_p, n_f = frames.shape
    flat = frames.reshape(n_frames, n_p * n_f)
    ends = np.arange(window - 1, n_frames - 1)
    if len(ends) == 0:
        raise ValueError("the clip is shorter than one window")
    starts = ends - window + 1
    view = np.lib.stride_tricks.sliding_window_view(flat, window, axis=0).transpose(0, 2, 1)[starts]
    keyed = np.concatenate(
        [situation[ends + 1, None].astype(np.float32), view.reshape(len(ends), -1)], axis=1
    )
    _, first, inverse = np.unique(keyed, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(first)  # unique windows in time order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    unique_of_end = rank[inverse]
    end_frame = ends[first[order]]
    participant, pos = np.nonzero(labels[:, ends + 1] >= 0)
    sample_label = labels[participant, ends[pos] + 1].astype(np.int8)
    sample_unique = unique_of_end[pos].astype(np.int32)
    counts = np.zeros((len(end_frame), len(target_names)), dtype=np.int32)
    np.add.at(counts, (sample_unique, sample_label), 1)
    keep = counts.sum(axis=1) > 0
    remap = np.cumsum(keep) - 1
    return WindowDataset(
        experiment=experiment,
        window=window,
        feature_names=tuple(feature_names),
        target_names=tuple(target_names),
        n_persons=n_p,
        frames=np.ascontiguousarray(flat, dtype=np.float32),
        end_frame=end_frame[keep].astype(np.int64),
        situation=situation[end_frame[keep] + 1].astype(np.int32),
        counts=counts[keep],
        sample_unique=remap[sample_unique].astype(np.int32),
        sample_label=sample_label,
        sample_participant=participant.astype(np.int16),
        sample_frame=(ends[pos] + 1).astype(np.int32),
        participant_ids=tuple(f"P{p + 1:02d}" for p in range(labels.shape[0])),
    )


def synthetic_dataset(
    experiment: str = "screen",
    window: int = 24,
    *,
    n_situations: int | None = None,
    situation_frames: int | None = None,
    n_participants: int = 15,
    seed: int = 0,
    temperature: float = 1.0,
    fixation_frames: float | None = None,
    noise: float = 0.03,
) -> WindowDataset:
    """A dataset in the paper's layout whose labels follow a known salience rule.

    Parameters
    ----------
    experiment : {"screen", "vr"}
    window : int
        Frames per window.
    n_situations, situation_frames : int, optional
        Default: the paper's clips (128 x 120 frames at 24 fps; 120 x 125 steps of 0.04 s).
    n_participants : int
        Participants per frame (the paper's 15).
    seed : int
    temperature : float
        Softmax temperature of target choice: small means everyone agrees.
    fixation_frames : float, optional
        Mean fixation length in frames (default about 330 ms screen, 800 ms VR).
    noise : float
        Share of fixations on nothing (excluded samples).
    """
    rng = np.random.default_rng(seed)
    if experiment == "screen":
        n_situations = 128 if n_situations is None else n_situations
        situation_frames = 120 if situation_frames is None else situation_frames
        frames, situation, salience, names, targets = _screen_frames(n_situations, situation_frames, rng)
        fixation_frames = 8.0 if fixation_frames is None else fixation_frames
    elif experiment == "vr":
        n_situations = 120 if n_situations is None else n_situations
        situation_frames = 125 if situation_frames is None else situation_frames
        frames, situation, salience, names, targets = _vr_frames(n_situations, situation_frames, rng)
        fixation_frames = 20.0 if fixation_frames is None else fixation_frames
    else:
        raise ValueError(f"unknown experiment {experiment!r}")
    labels = _looks(salience, n_participants, fixation_frames, temperature, noise, rng)
    return windows_from_samples(experiment, window, frames, situation, labels, names, targets)
