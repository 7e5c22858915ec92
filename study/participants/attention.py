"""The salience attention model (``attention.model: salience``): which target a participant looks at, and when.

This is the model of earlier runs, kept so that they reproduce; its target choice is a
per-cue salience softmax, the family of the Mashaghi baseline. The social model
(:mod:`study.participants.social`) is chosen with ``model: social``;
:func:`simulate_looks` runs whichever the protocol names.

Every target has a log-salience per frame, a weighted sum of its social cues
(talking, waving, pointing, being pointed at, entering or moving, nearness and
how central it is). A participant's gaze is a semi-Markov process over targets:

* a fixation (a head dwell in VR) lasts a gamma-distributed time;
* at its end the participant re-fixates the same target with probability
  ``inertia`` (gaze inertia), looks at nothing with probability ``noise_share``,
  or picks a present target with probability ``softmax(salience / temperature)``;
* a sudden rise of another target's salience (an onset: someone starts talking,
  waving, entering) interrupts the fixation with probability
  ``capture_probability`` after a reaction latency, and the next fixation goes
  to that target;
* each participant has fixed preferences (an additive bias per target) and
  their own cue weights (a log-normal factor per cue);
* in the last ``fatigue.last_s`` seconds the temperature and the noise share rise
  linearly (the paper's participants tired in the last minute, section 6).
"""

from __future__ import annotations

import numpy as np

from study.participants.config import AttentionConfig, SalienceWeights
from study.participants.looks import NOTHING, Looks, looks_from_starts
from study.participants.social import simulate_social_looks
from study.schedule.model import Schedule
from study.schedule.targets import TargetTracks

__all__ = ["NOTHING", "Looks", "cue_channels", "salience", "simulate_looks"]

_CUES = (
    "talking",
    "waving",
    "pointing",
    "pointed_at",
    "moving",
    "crossed_arms",
    "conversation",
    "proximity",
    "centrality",
)


def cue_channels(schedule: Schedule, tracks: TargetTracks) -> dict[str, np.ndarray]:
    """Each salience cue per frame and target, shape (n_frames, n_targets).

    Person cues come from the schedule's features (by feature name); the box
    (screen) is pointed at by every pointing person, as in the paper's 2D
    animation, where people point at the box.
    """
    features = schedule.features
    names = list(schedule.feature_names)
    n_frames, n_persons, _ = features.shape
    n_targets = tracks.n_targets
    out = {cue: np.zeros((n_frames, n_targets)) for cue in _CUES}

    def feature(name: str) -> np.ndarray:
        return features[:, :, names.index(name)].astype(np.float64)

    talking = feature("talking")
    out["talking"][:, :n_persons] = talking
    if "characteristic" in names:  # VR, section 3.1.3.2
        kind = feature("characteristic")
        out["waving"][:, :n_persons] = kind == 4
        out["pointing"][:, :n_persons] = kind == 8
        out["moving"][:, :n_persons] = np.isin(kind, (2, 3, 7))
        out["crossed_arms"][:, :n_persons] = kind == 5
        out["conversation"][:, :n_persons] = kind == 6
        out["pointed_at"][:, :n_persons] = feature("pointed_at_by")
    else:  # screen, section 3.1.3.1
        out["waving"][:, :n_persons] = feature("waving")
        pointing = feature("pointing")
        out["pointing"][:, :n_persons] = pointing
        out["moving"][:, :n_persons] = feature("movement") > 0
        if n_targets > n_persons:  # the box is pointed at by every pointing person
            out["pointed_at"][:, n_persons] = (pointing * feature("presence")).sum(axis=1)
    distance = tracks.distance_m
    present = tracks.present
    if present.any():
        near, far = float(distance[present].min()), float(distance[present].max())
    else:
        near, far = 0.0, 1.0
    out["proximity"] = np.clip((far - distance) / max(far - near, 1e-9), 0.0, 1.0)
    out["centrality"] = np.clip(1.0 - np.abs(tracks.angle_deg) / 90.0, -1.0, 1.0)
    if n_targets > n_persons:  # the box's draw is its own baseline, not nearness or centrality
        out["proximity"][:, n_persons:] = 0.0
        out["centrality"][:, n_persons:] = 0.0
    return out


def salience(
    cues: dict[str, np.ndarray],
    present: np.ndarray,
    weights: SalienceWeights,
    factors: dict[str, float] | None = None,
    box_index: int | None = None,
) -> np.ndarray:
    """Log-salience per frame and target; ``-inf`` where a target is absent.

    Parameters
    ----------
    cues : dict of ndarray
        From :func:`cue_channels`.
    present : ndarray of bool, shape (n_frames, n_targets)
    weights : SalienceWeights
    factors : dict of float, optional
        A participant's multiplicative factor per cue (default 1).
    box_index : int, optional
        The box's target index (screen), which gets ``weights.box`` as baseline.
    """
    factors = factors or {}
    total = np.zeros(present.shape)
    for cue in _CUES:
        total += getattr(weights, cue) * factors.get(cue, 1.0) * cues[cue]
    if box_index is not None:
        total[:, box_index] += weights.box
    return np.where(present, total, -np.inf)


def _onsets(value: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames and targets where log-salience rises by at least ``threshold`` (or a target appears)."""
    previous = np.vstack([value[:1], value[:-1]])
    finite = np.isfinite(value)
    with np.errstate(invalid="ignore"):
        rise = np.where(np.isfinite(previous), value - previous, np.inf)
    frames, targets = np.nonzero(finite & (rise >= threshold))
    keep = frames > 0
    return frames[keep], targets[keep]


def simulate_looks(
    schedule: Schedule,
    tracks: TargetTracks,
    config: AttentionConfig,
    rng: np.random.Generator,
    *,
    end_ms: float | None = None,
) -> Looks:
    """Draw one participant's look sequence over the whole stimulus.

    Parameters
    ----------
    schedule : Schedule
    tracks : TargetTracks
        From :func:`study.participants.targets.target_tracks`.
    config : AttentionConfig
    rng : numpy.random.Generator
        This participant's generator (``make_rng(seed, experiment, participant)``).
    end_ms : float, optional
        Simulate until this stimulus time (default: the end of the last frame).

    Returns
    -------
    Looks
        Looks covering ``[0, end_ms)``.

    Notes
    -----
    ``config.model`` picks the generative model: this module's salience
    softmax (``salience``) or :func:`study.participants.social.simulate_social_looks`
    (``social``).
    """
    frame_ms = 1000.0 / schedule.rate_hz
    stimulus_ms = schedule.n_frames * frame_ms
    end_ms = stimulus_ms if end_ms is None else end_ms
    if config.model == "social":
        return simulate_social_looks(schedule, tracks, config, rng, end_ms)
    box_index = tracks.n_targets - 1 if tracks.n_targets > schedule.features.shape[1] else None
    factors = {cue: float(rng.lognormal(0.0, config.weight_sd)) for cue in _CUES}
    bias = rng.normal(0.0, config.preference_sd, tracks.n_targets)
    value = salience(cue_channels(schedule, tracks), tracks.visible, config.weights, factors, box_index) + bias
    onset_frames, onset_targets = _onsets(value, config.capture_threshold)
    onset_ms = onset_frames * frame_ms
    shape = config.fixation_shape
    scale = config.fixation_mean_ms / shape
    latency_shape = 4.0

    starts: list[float] = []
    targets: list[int] = []
    t = 0.0
    current = NOTHING
    forced: int | None = None
    while t < end_ms:
        frame = min(int(t / frame_ms), schedule.n_frames - 1)
        row = value[frame]
        available = np.isfinite(row)
        tired = config.fatigue.tiredness(t, stimulus_ms)
        temperature = config.temperature * (1.0 + (config.fatigue.temperature - 1.0) * tired)
        noise = config.fatigue.noise_share(config.noise_share, tired)
        if forced is not None and available[forced]:
            choice = forced
        elif current != NOTHING and available[current] and rng.random() < config.inertia:
            choice = current
        elif not available.any() or rng.random() < noise:
            choice = NOTHING
        else:
            logits = np.where(available, row / temperature, -np.inf)
            p = np.exp(logits - logits[available].max())
            choice = int(rng.choice(len(row), p=p / p.sum()))
        forced = None
        end = t + max(rng.gamma(shape, scale), 40.0)
        # Attentional capture: an onset of another target during this fixation.
        lo, hi = np.searchsorted(onset_ms, [t + 50.0, end])
        for j in range(lo, hi):
            if onset_targets[j] != choice:
                if rng.random() < config.capture_probability:
                    latency = rng.gamma(latency_shape, config.capture_latency_ms / latency_shape)
                    end = min(end, onset_ms[j] + latency) if onset_ms[j] + latency > t + 50.0 else end
                    forced = int(onset_targets[j])
                break
        starts.append(t)
        targets.append(choice)
        current = choice
        t = end
    return looks_from_starts(starts, targets, max(t, end_ms))
