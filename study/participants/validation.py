"""Validation statistics of a participant group's gaze, from the labels the participants stage wrote.

Each statistic is one a published study of human viewers reports for a social
scene, so that a simulated group can be set beside people
(``benchmarks/gaze_validation.py`` prints them with the published figures and
their sources). They are computed from the per-frame labels (participants x
frames, :func:`study.participants.files.load_labels`), so recorded and
simulated groups are measured alike, at the stimulus's frame resolution
(41.7 ms on the screen, 40 ms in VR).

The published figures (:data:`PUBLISHED`) are written here once: the
benchmark and the report's participants section both show them through
:func:`validation_rows`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from study.participants.labelling import oracle_ceiling
from study.participants.social import ONSET_KINDS, onsets, pointing_onsets, social_cues
from study.schedule.model import Schedule
from study.schedule.targets import TargetTracks
from study.seeds import make_rng

LATENCY_WINDOW_MS = 2000.0
"""An onset's first look counts if it comes within 2 s."""

TURN_WINDOW_MS = (1000.0, 2000.0)
"""A shift to the next speaker counts from 1 s before to 2 s after the new turn starts."""

POINT_WINDOW_MS = 1000.0
"""The issue's window after a point: a look at the pointed-at target within 1 s."""

CHANCE_DRAWS = 20
"""Shuffled onsets per speaker change in the chance baseline of the anticipation share."""


@dataclass(frozen=True)
class PublishedFigure:
    """A published figure for people watching a comparable scene, and where it comes from (what it measures)."""

    figure: str
    source: str


PUBLISHED: dict[str, PublishedFigure] = {
    "dwell": PublishedFigure(
        "fixation 260-330 ms mean",
        "Rayner 1998, Psychol. Bull. 124:372 (scene perception); a fixation, not a dwell: a dwell on one "
        "person merges its refixations and is longer. VR head dwell: no published figure",
    ),
    "latency": PublishedFigure(
        "about 200 ms",
        "a saccade to a visual onset (Carpenter 1988, Movements of the Eyes); not per onset kind, not "
        "frame-binned; no published figure per kind for such scenes",
    ),
    "speaker": PublishedFigure(
        "no published figure", "viewers look at the speaker (Hirvenkari et al. 2013); no share found"
    ),
    "anticipation": PublishedFigure(
        "a minority",
        "gaze 'followed, rather than predicted' the speaker change (Hirvenkari et al. 2013, PLoS ONE 8:e71569, "
        "abstract; no share given); adults do anticipate some turns (Casillas and Frank 2017)",
    ),
    "point": PublishedFigure("no published figure", ""),
    "agreement": PublishedFigure(
        "no published figure",
        "the salience model was calibrated to the paper's training accuracies (screen ~67 %, VR ~75 %, 15 people)",
    ),
}
"""The published human figure of each statistic, by :func:`validation_rows`'s keys (one place for both readers)."""


@dataclass(frozen=True)
class GazeValidation:
    """A group's gaze statistics (see :func:`gaze_statistics`).

    Attributes
    ----------
    dwell_ms : ndarray of float64
        Every dwell: a run of consecutive frames with one label, in ms (runs that touch the
        recording's start or end, or an excluded frame, are left out: their length is not known).
    onset_latency_ms : dict of str to ndarray
        Per onset kind (:data:`study.participants.social.ONSET_KINDS`): the latency from the
        onset to the first frame on that person, for every participant not on them at the
        onset who looks within :data:`LATENCY_WINDOW_MS`.
    onset_looked_share : dict of str to float
        Per onset kind: the share of those participants who look within the window.
    speaker_share : float
        Share of labelled frames with exactly one person talking that are on that person.
    anticipation_share : float
        Of the first shifts to the next speaker around a speaker change (participants not on
        them 1 s before), the share that come before the new turn starts.
    n_speaker_shifts : int
    anticipation_chance : float
        The same share with every speaker change moved to random frames on which the new speaker
        is visible (:data:`CHANCE_DRAWS` per change): what the window alone gives, for gaze
        unrelated to the turn.
    point_share : float
        Share of (participant, point) pairs with a look at the pointed-at target within 1 s.
    n_points : int
    agreement : float
        Share of labelled frames on the frame's majority target (the oracle ceiling).
    """

    dwell_ms: np.ndarray
    onset_latency_ms: dict[str, np.ndarray]
    onset_looked_share: dict[str, float]
    speaker_share: float
    anticipation_share: float
    n_speaker_shifts: int
    anticipation_chance: float
    point_share: float
    n_points: int
    agreement: float


def dwell_durations_ms(labels: np.ndarray, frame_ms: float) -> np.ndarray:
    """Every complete run of one label (not touching an edge or an excluded frame), in ms.

    Examples
    --------
    Two participants at 40 ms a frame: runs 1,1 | 2,2,2 | 1 (the outer two touch the edges),
    and -1 | 0,0 | -1 (bounded by excluded frames): one complete run of 3 frames.

    >>> import numpy as np
    >>> dwell_durations_ms(np.array([[1, 1, 2, 2, 2, 1], [-1, 0, 0, -1, -1, -1]]), 40.0)
    array([120.])
    """
    out: list[np.ndarray] = []
    for row in np.asarray(labels):
        change = np.nonzero(np.diff(row) != 0)[0] + 1
        start = np.concatenate([[0], change])
        stop = np.concatenate([change, [len(row)]])
        inner = (start > 0) & (stop < len(row))
        label = row[start]
        before = row[np.maximum(start - 1, 0)]
        after = row[np.minimum(stop, len(row) - 1)]
        keep = inner & (label >= 0) & (before >= 0) & (after >= 0)
        out.append((stop - start)[keep] * frame_ms)
    return np.concatenate(out).astype(np.float64) if out else np.empty(0)


def _first_on(labels: np.ndarray, target: int, lo: int, hi: int) -> np.ndarray:
    """Per participant: the first frame in ``[lo, hi)`` labelled ``target``, or -1."""
    window = labels[:, lo:hi] == target
    found = window.any(axis=1)
    return np.where(found, lo + window.argmax(axis=1), -1)


def _turn_shifts(labels: np.ndarray, frame: int, target: int, before: int, after: int) -> list[bool]:
    """For the participants not on ``target`` ``before`` frames ahead of ``frame``: is their first look
    at it within ``[frame - before, frame + after)`` ahead of ``frame``? (one entry per participant who looks)"""
    lo = frame - before
    away = (labels[:, lo] != target) & (labels[:, lo] >= 0)
    first = _first_on(labels[away], target, lo, min(labels.shape[1], frame + after))
    return (first[first >= 0] < frame).tolist()


def gaze_statistics(
    labels: np.ndarray, schedule: Schedule, tracks: TargetTracks, seed: int = 0, chance_draws: int = CHANCE_DRAWS
) -> GazeValidation:
    """The validation statistics of one experiment's labels.

    Parameters
    ----------
    labels : ndarray of int, shape (participants, frames)
        Target index per frame, -1 where excluded (:func:`study.participants.files.load_labels`).
    schedule : Schedule
        The stimulus the participants watched (its talking, pointing, moving features).
    tracks : TargetTracks
        Its targets' areas of interest (who is visible).
    seed : int
        Drives the shuffled onsets of the anticipation share's chance baseline.
    chance_draws : int
        Shuffled onsets per speaker change in that baseline.

    Returns
    -------
    GazeValidation
    """
    labels = np.asarray(labels, dtype=np.int64)
    n_frames = labels.shape[1]
    frame_ms = 1000.0 / schedule.rate_hz
    cues = social_cues(schedule, tracks)

    def frames(ms: float) -> int:
        return int(round(ms / frame_ms))

    latency: dict[str, list[float]] = {kind: [] for kind in ONSET_KINDS}
    asked: dict[str, int] = dict.fromkeys(ONSET_KINDS, 0)
    turn_first: list[bool] = []
    changes: list[tuple[int, int]] = []
    before, after = frames(TURN_WINDOW_MS[0]), frames(TURN_WINDOW_MS[1])
    for onset in onsets(cues, schedule.rate_hz, 1500.0):
        f = frames(onset.time_ms)
        away = (labels[:, f] != onset.target) & (labels[:, f] >= 0)
        first = _first_on(labels[away], onset.target, f, min(n_frames, f + frames(LATENCY_WINDOW_MS)))
        asked[onset.kind] += int(away.sum())
        latency[onset.kind].extend(((first[first >= 0] - f) * frame_ms).tolist())
        if onset.speaker_change and f >= before:
            turn_first.extend(_turn_shifts(labels, f, onset.target, before, after))
            changes.append((f, onset.target))
    chance: list[bool] = []
    rng = make_rng(seed, "validation", "anticipation_chance")
    for _, target in changes:
        # Frames the new speaker is visible on, at the window's start and at the (shuffled) onset.
        where = np.nonzero(cues.visible[before:, target] & cues.visible[: n_frames - before, target])[0] + before
        for f in rng.choice(where, chance_draws) if len(where) else ():
            chance.extend(_turn_shifts(labels, int(f), target, before, after))

    one_speaker = cues.talking.sum(axis=1) == 1
    speaker = cues.talking.argmax(axis=1)
    on_frames = labels[:, one_speaker]
    labelled = on_frames >= 0
    speaker_share = float((on_frames == speaker[one_speaker])[labelled].mean()) if labelled.any() else float("nan")

    hits: list[bool] = []
    for time_ms, target in pointing_onsets(cues, schedule.rate_hz):
        f = frames(time_ms)
        window = labels[:, f : min(n_frames, f + frames(POINT_WINDOW_MS) + 1)]
        seen = (window >= 0).any(axis=1)
        hits.extend((window == target).any(axis=1)[seen].tolist())

    return GazeValidation(
        dwell_ms=dwell_durations_ms(labels, frame_ms),
        onset_latency_ms={kind: np.asarray(v) for kind, v in latency.items()},
        onset_looked_share={
            kind: len(latency[kind]) / asked[kind] if asked[kind] else float("nan") for kind in ONSET_KINDS
        },
        speaker_share=speaker_share,
        anticipation_share=float(np.mean(turn_first)) if turn_first else float("nan"),
        n_speaker_shifts=len(turn_first),
        anticipation_chance=float(np.mean(chance)) if chance else float("nan"),
        point_share=float(np.mean(hits)) if hits else float("nan"),
        n_points=len(hits),
        agreement=oracle_ceiling(labels, tracks.n_targets),
    )


@dataclass(frozen=True)
class ValidationRow:
    """One row of the validation table: a statistic, this group's value, the published figure and its source."""

    statistic: str
    value: str
    published: str
    source: str


def validation_rows(stats: GazeValidation) -> list[ValidationRow]:
    """The validation table of one group, as the benchmark prints it and the report shows it.

    Examples
    --------
    >>> import numpy as np
    >>> from study.schedule import VRScheduleConfig, build_schedule
    >>> from study.participants import target_tracks
    >>> schedule = build_schedule("vr", VRScheduleConfig(permutations=1, situations_per_permutation=1), 1)
    >>> labels = np.zeros((2, schedule.n_frames), dtype=np.int64)
    >>> rows = validation_rows(gaze_statistics(labels, schedule, target_tracks(schedule)))
    >>> rows[-1].statistic, rows[-1].value, rows[-1].published
    ('agreement (share of frames on the majority)', '100.0%', 'no published figure')
    """

    def row(statistic: str, value: str, key: str) -> ValidationRow:
        return ValidationRow(statistic, value, PUBLISHED[key].figure, PUBLISHED[key].source)

    dwell = stats.dwell_ms
    if len(dwell):
        q1, median, q3 = np.percentile(dwell, [25, 50, 75])
        dwell_text = f"{median:.0f} ({q1:.0f}-{q3:.0f}), {dwell.mean():.0f}"
    else:
        dwell_text = "no complete dwell"
    rows = [row("dwell duration ms: median (IQR), mean", dwell_text, "dwell")]
    for kind in ONSET_KINDS:
        latency = stats.onset_latency_ms[kind]
        if len(latency):
            value = f"{np.median(latency):.0f} ms (n {len(latency)}, {stats.onset_looked_share[kind]:.0%} looked)"
            rows.append(row(f"onset-to-first-look latency, {kind}: median", value, "latency"))
    rows.append(row("share of gaze on the current speaker", f"{stats.speaker_share:.1%}", "speaker"))
    value = f"{stats.anticipation_share:.1%} (n {stats.n_speaker_shifts}; chance {stats.anticipation_chance:.1%})"
    rows.append(row("share of shifts to next speaker before onset", value, "anticipation"))
    rows.append(
        row("looks at the pointed-at target within 1 s", f"{stats.point_share:.1%} (n {stats.n_points})", "point")
    )
    rows.append(row("agreement (share of frames on the majority)", f"{stats.agreement:.1%}", "agreement"))
    return rows
