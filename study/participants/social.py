"""The social attention model (``attention.model: social``): gaze at people as a race of social events.

Generative structure
--------------------
A participant's gaze is a semi-Markov process of fixations (head dwells in VR)
over the targets. It is not a per-frame choice from a weighted salience sum
(the family of the Mashaghi attention equation the train stage uses as a
baseline): what happens next depends on the participant's history, on their
own traits and on the timing of events, through two kinds of transitions.

*Exogenous shifts* are events the scene triggers. Before the loop, each
mechanism turns the schedule's events into *triggers* ``(time, target)``, each
kept with the mechanism's probability and delayed by its own latency
distribution. A fixation of planned (gamma) duration ends early at the first
trigger of another visible target after a 50 ms refractory time, and the next
fixation goes to that target (a race between the endogenous clock and the
triggers). A trigger of the target already looked at is spent.

*Endogenous shifts* end a fixation when its gamma-distributed duration runs
out. The next target is chosen by a sequence of mechanism-specific decisions,
the first that fires wins: a look at nothing (noise), following the looked-at
person's head direction, staying (inertia), a random choice (fatigue), a
speaker (the participant's speaker preference), a mover (their motion
preference; the current one stays a candidate), else any other visible
target; the last three choices are weighted by inhibition of return.

Mechanisms and defaults
-----------------------
``onset_capture``
    A person's onset (starts to move, appears, waves, points or talks)
    triggers a look after a gamma latency whose mean depends on the kind.
    Saccadic reaction times to a visual onset are about 200 ms and more
    (Findlay and Walker 1999, Behav. Brain Sci. 22:661, the model's section
    on saccade latency); motion onsets capture attention on their own
    (Abrams and Christ 2003, Psychol. Sci. 14:427), so the defaults put motion
    at 200 ms, gestures at 230-250 ms and speech, an auditory onset that must
    be located, at 300 ms: the issue's 200-300 ms range. No published figure
    gives the per-kind values for these stimuli; VR adds 100 ms for the head
    turn (an assumption). Capture probability 0.7 is the salience model's.
``point_following``
    A pointing onset (the screen's people point at the box; in VR
    ``pointed_at_by`` rises on the target) triggers a second look, at the
    pointed-at target, 500 ms after the onset on average (after the look at
    the pointer itself): pointing cues orienting as gaze does (Langton,
    Watt and Bruce 2000, Trends Cogn. Sci. 4:50). Probability 0.6 and the
    latency are assumptions; no published figure for these stimuli.
``head_following``
    A person who does not talk turns their head to whoever talks, and in VR a
    person in a conversation to their partner; the schedule has no head
    direction, so this is derived from those features. At the end of a look at
    such a person the participant follows the head to its target with
    probability 0.3 (gaze following, Friesen and Kingstone 1998, Psychon.
    Bull. Rev. 5:490; the probability is an assumption).
``turn_taking``
    A talk onset is a speaker change when someone else talked within the last
    1.5 s. With probability 0.25 the participant shifts to the next speaker
    before the turn starts (gamma lead, mean 250 ms); otherwise with
    probability 0.85 after it, at the talking latency. Viewers of a two-person
    conversation mostly *follow* rather than predict the speaker change
    (Hirvenkari et al. 2013, PLoS ONE 8:e71569, abstract); adults do make
    anticipatory switches, more after questions (Casillas and Frank 2017,
    J. Mem. Lang. 92:234); the 0.25 share and the lead are assumptions in
    keeping with both. With the mechanism off, a talk onset is an ordinary
    onset of ``onset_capture``.
``inhibition_of_return``
    The chance of choosing a target the gaze left ``dt`` ms ago is multiplied
    by ``1 - depth * exp(-dt / time_constant)``: 0.5 and 1000 ms, the order
    of the second-long inhibition of return in free viewing (Klein 2000,
    Trends Cogn. Sci. 4:138; Klein and MacInnes 1999, Psychol. Sci. 10:346);
    the exact values are assumptions.
``individual_differences``
    Each participant draws a speaker preference and a motion preference from
    Beta distributions (means 0.6 and 0.35, concentration 8) and a log-normal
    factor on their fixation durations (sd 0.15): fixation durations are a
    stable trait of a viewer (Henderson and Luke 2014, J. Exp. Psychol. Hum.
    Percept. Perform. 40:1390); the values are assumptions. Off: everyone has
    the means and factor 1.
``fatigue``
    Over the attention section's last ``fatigue.last_s`` seconds the noise share
    rises by ``fatigue.noise`` and up to ``random_share`` of free choices are
    made at random (the paper's participants tired in the last minute,
    section 6).

The latencies are those of the decision to look. In VR the labels see a look
when the head arrives, and a head turn lasts 150 ms + 3.5 ms per degree
(:mod:`study.participants.simulate_vr`), so latencies measured from the labels
(:mod:`study.participants.validation`) are longer there by about that much.

Fixation durations keep the attention section's gamma (mean 330 ms, shape 3:
scene viewing's mean fixation of about 330 ms, Rayner 1998, Psychol. Bull.
124:372) or the VR section's 800 ms head dwell.

Random streams
--------------
Every mechanism draws from its own generator (:func:`study.seeds.make_rng`
of one number drawn from the participant's generator and the mechanism's
name), so that turning one mechanism off leaves the others' draws as they
were: an ablation compares like with like.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from study.participants.config import AttentionConfig
from study.participants.looks import NOTHING, Looks, looks_from_starts
from study.participants.social_config import SocialAttentionConfig
from study.schedule.model import Schedule
from study.schedule.targets import TargetTracks
from study.seeds import make_rng

ONSET_KINDS = ("moving", "entering", "waving", "pointing", "talking")
"""The kinds of onset that capture gaze, as :class:`study.participants.social_config.OnsetLatencies` names them."""

_REFRACTORY_MS = 50.0  # no shift within the first 50 ms of a fixation (saccade programming)
_MIN_FIXATION_MS = 40.0


@dataclass(frozen=True)
class SocialCues:
    """What the mechanisms read from a schedule, per frame and target.

    Attributes
    ----------
    visible : ndarray of bool, shape (n_frames, n_targets)
    talking, moving, waving, pointing : ndarray of bool, shape (n_frames, n_targets)
        Persons only (the box never is).
    pointed_at : ndarray of float64, shape (n_frames, n_targets)
        How many people point at the target.
    head_target : ndarray of int64, shape (n_frames, n_targets)
        Whom each person's head is turned to, or :data:`NOTHING`.
    box : int or None
        The box's target index (screen).
    """

    visible: np.ndarray
    talking: np.ndarray
    moving: np.ndarray
    waving: np.ndarray
    pointing: np.ndarray
    pointed_at: np.ndarray
    head_target: np.ndarray
    box: int | None


@dataclass(frozen=True)
class Onset:
    """One onset in the stimulus: ``kind`` (of :data:`ONSET_KINDS`) of ``target`` at ``time_ms``."""

    time_ms: float
    target: int
    kind: str
    speaker_change: bool = False


def social_cues(schedule: Schedule, tracks: TargetTracks) -> SocialCues:
    """Read the mechanisms' cues from the schedule's per-person features.

    Examples
    --------
    >>> from study.schedule import VRScheduleConfig, build_schedule
    >>> from study.participants import target_tracks
    >>> schedule = build_schedule("vr", VRScheduleConfig(permutations=1, situations_per_permutation=1), 1)
    >>> cues = social_cues(schedule, target_tracks(schedule))
    >>> cues.head_target.shape == (schedule.n_frames, 3), cues.box
    (True, None)
    """
    features = schedule.features
    names = list(schedule.feature_names)
    n_frames, n_persons, _ = features.shape
    n_targets = tracks.n_targets
    zeros = np.zeros((n_frames, n_targets), dtype=bool)
    talking, moving, waving, pointing = zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy()
    conversation = zeros.copy()
    pointed_at = np.zeros((n_frames, n_targets))

    def feature(name: str) -> np.ndarray:
        return features[:, :, names.index(name)].astype(np.float64)

    talking[:, :n_persons] = feature("talking") > 0
    if "characteristic" in names:  # VR, section 3.1.3.2
        kind = feature("characteristic")
        waving[:, :n_persons] = kind == 4
        pointing[:, :n_persons] = kind == 8
        moving[:, :n_persons] = np.isin(kind, (2, 3, 7))
        conversation[:, :n_persons] = kind == 6
        pointed_at[:, :n_persons] = feature("pointed_at_by")
    else:  # screen, section 3.1.3.1: people point at the box
        waving[:, :n_persons] = feature("waving") > 0
        pointing[:, :n_persons] = feature("pointing") > 0
        moving[:, :n_persons] = feature("movement") > 0
        if n_targets > n_persons:
            pointed_at[:, n_persons] = (feature("pointing") * feature("presence")).sum(axis=1)
    visible = tracks.visible
    box = n_targets - 1 if n_targets > n_persons else None
    head = np.full((n_frames, n_targets), NOTHING, dtype=np.int64)
    for k in range(n_persons):
        others = visible.copy()
        others[:, k] = False
        if box is not None:
            others[:, box] = False
        # A listener turns to a speaker (the first one, if several talk).
        speaker = others & talking
        has = speaker.any(axis=1) & ~talking[:, k] & visible[:, k]
        head[has, k] = speaker[has].argmax(axis=1)
        # In VR a person in a conversation turns to the partner while nobody talks.
        partner = others & conversation
        chat = ~has & conversation[:, k] & partner.any(axis=1) & visible[:, k]
        head[chat, k] = partner[chat].argmax(axis=1)
    return SocialCues(visible, talking, moving, waving, pointing, pointed_at, head, box)


def onsets(cues: SocialCues, rate_hz: float, max_gap_ms: float) -> list[Onset]:
    """Every onset of the stimulus in time order; a talk onset after another person's talk is a speaker change.

    An onset is a frame (after the first) on which a cue switches on for a
    visible target, or on which a person becomes visible (``entering``).
    """
    frame_ms = 1000.0 / rate_hz
    gap_frames = int(np.ceil(max_gap_ms / frame_ms))
    found: list[Onset] = []
    channels = {
        "entering": cues.visible,
        "moving": cues.moving,
        "waving": cues.waving,
        "pointing": cues.pointing,
        "talking": cues.talking,
    }
    for kind in ONSET_KINDS:
        value = channels[kind]
        rise = value[1:] & ~value[:-1] & cues.visible[1:]
        if cues.box is not None:
            rise[:, cues.box] = False
        for f, k in zip(*np.nonzero(rise)):
            frame = int(f) + 1
            change = False
            if kind == "talking":
                recent = cues.talking[max(0, frame - gap_frames) : frame].copy()
                recent[:, k] = False
                change = bool(recent.any())
            found.append(Onset(frame * frame_ms, int(k), kind, change))
    found.sort(key=lambda o: (o.time_ms, o.target, ONSET_KINDS.index(o.kind)))
    return found


def pointing_onsets(cues: SocialCues, rate_hz: float) -> list[tuple[float, int]]:
    """(time_ms, target) where the number of people pointing at a target rises."""
    frame_ms = 1000.0 / rate_hz
    value = cues.pointed_at
    rise = (value[1:] > value[:-1]) & cues.visible[1:]
    return [((int(f) + 1) * frame_ms, int(k)) for f, k in zip(*np.nonzero(rise))]


@dataclass(frozen=True)
class Traits:
    """One participant's individual differences."""

    speaker_preference: float
    motion_preference: float
    duration_factor: float


def draw_traits(config: SocialAttentionConfig, rng: np.random.Generator) -> Traits:
    """A participant's preferences and fixation-duration factor (the means when the mechanism is off)."""
    section = config.individual_differences
    c = section.concentration

    def beta(mean: float) -> float:
        value = float(rng.beta(max(mean * c, 1e-3), max((1 - mean) * c, 1e-3)))
        return value if section.enabled else mean

    speaker, motion = beta(section.speaker_preference), beta(section.motion_preference)
    factor = float(rng.lognormal(0.0, section.duration_sd))
    return Traits(speaker, motion, factor if section.enabled else 1.0)


def triggers(
    cues: SocialCues, rate_hz: float, config: SocialAttentionConfig, streams: dict[str, np.random.Generator]
) -> tuple[np.ndarray, np.ndarray]:
    """The exogenous shifts of one participant: times (ms, sorted) and targets.

    Every onset draws from each stream it could use whether or not the
    mechanism is on, so switching one off leaves the others' draws unchanged.
    """
    capture, turns, follow = config.onset_capture, config.turn_taking, config.point_following
    times: list[float] = []
    targets: list[int] = []
    for onset in onsets(cues, rate_hz, turns.max_gap_ms):
        mean = getattr(capture.latency_ms, onset.kind)
        u_capture = streams["onset_capture"].random()
        latency = streams["onset_capture"].gamma(capture.latency_shape, mean / capture.latency_shape)
        if onset.speaker_change:
            u_anticipate, u_react = streams["turn_taking"].random(2)
            lead = streams["turn_taking"].gamma(turns.lead_shape, turns.lead_ms / turns.lead_shape)
            if turns.enabled:
                if u_anticipate < turns.anticipation_probability:
                    times.append(max(onset.time_ms - lead, 0.0))
                    targets.append(onset.target)
                elif u_react < turns.reactive_probability:
                    times.append(onset.time_ms + latency)
                    targets.append(onset.target)
                continue
        if capture.enabled and u_capture < capture.probability:
            times.append(onset.time_ms + latency)
            targets.append(onset.target)
    for time_ms, target in pointing_onsets(cues, rate_hz):
        u = streams["point_following"].random()
        latency = streams["point_following"].gamma(follow.latency_shape, follow.latency_ms / follow.latency_shape)
        if follow.enabled and u < follow.probability:
            times.append(time_ms + latency)
            targets.append(target)
    order = np.argsort(np.asarray(times), kind="stable")
    return np.asarray(times, dtype=np.float64)[order], np.asarray(targets, dtype=np.int64)[order]


def simulate_social_looks(
    schedule: Schedule,
    tracks: TargetTracks,
    config: AttentionConfig,
    rng: np.random.Generator,
    end_ms: float,
) -> Looks:
    """Draw one participant's look sequence with the social model (see the module docstring).

    The arguments and the result are :func:`study.participants.attention.simulate_looks`'s, which
    calls this for ``config.model == "social"`` (with ``end_ms`` given); ``config`` gives the ``social`` section and the
    shared fixation, inertia, noise and fatigue keys.

    Examples
    --------
    >>> from study.schedule import VRScheduleConfig, build_schedule
    >>> from study.participants import VRParticipantsConfig, target_tracks
    >>> schedule = build_schedule("vr", VRScheduleConfig(permutations=1, situations_per_permutation=1), 1)
    >>> attention = VRParticipantsConfig().simulation.attention.model_copy(update={"model": "social"})
    >>> end_ms = schedule.n_frames * 40.0
    >>> looks = simulate_social_looks(schedule, target_tracks(schedule), attention, np.random.default_rng(0), end_ms)
    >>> bool(looks.start_ms[0] == 0.0 and (looks.end_ms[:-1] == looks.start_ms[1:]).all())
    True
    """
    social = config.social
    base = int(rng.integers(0, 2**62))
    streams = {
        name: make_rng(base, "attention", name)
        for name in ("traits", "fixations", "onset_capture", "turn_taking", "point_following")
    }
    cues = social_cues(schedule, tracks)
    traits = draw_traits(social, streams["traits"])
    trigger_ms, trigger_target = triggers(cues, schedule.rate_hz, social, streams)
    frame_ms = 1000.0 / schedule.rate_hz
    stimulus_ms = schedule.n_frames * frame_ms
    choose = _Chooser(cues, config, traits, streams["fixations"], stimulus_ms)
    scale = config.fixation_mean_ms * traits.duration_factor / config.fixation_shape
    draw = streams["fixations"]

    starts: list[float] = []
    targets: list[int] = []
    t, current, forced, next_trigger = 0.0, NOTHING, NOTHING, 0
    while t < end_ms:
        frame = min(int(t / frame_ms), schedule.n_frames - 1)
        if forced != NOTHING and cues.visible[frame, forced]:
            choice = forced
        else:
            choice = choose(t, frame, current)
        forced = NOTHING
        end = t + max(draw.gamma(config.fixation_shape, scale), _MIN_FIXATION_MS)
        # The race: the first trigger of another visible target before the planned end wins.
        while next_trigger < len(trigger_ms) and trigger_ms[next_trigger] < end:
            at = max(float(trigger_ms[next_trigger]), t + _REFRACTORY_MS)
            target = int(trigger_target[next_trigger])
            next_trigger += 1
            at_frame = min(int(at / frame_ms), schedule.n_frames - 1)
            if target != choice and at < end and cues.visible[at_frame, target]:
                end, forced = at, target
                break
        if choice != current and current != NOTHING:
            choose.left(current, t)
        starts.append(t)
        targets.append(choice)
        current = choice
        t = end
    return looks_from_starts(starts, targets, max(t, end_ms))


class _Chooser:
    """The endogenous choice of the next target, and the inhibition of return it keeps."""

    def __init__(
        self, cues: SocialCues, config: AttentionConfig, traits: Traits, rng: np.random.Generator, stimulus_ms: float
    ) -> None:
        self.cues, self.config, self.traits, self.rng = cues, config, traits, rng
        self.stimulus_ms = stimulus_ms
        self.left_ms = np.full(cues.visible.shape[1], -np.inf)
        self.weight = np.ones(cues.visible.shape[1])
        if cues.box is not None:
            self.weight[cues.box] = config.social.box_weight

    def left(self, target: int, t: float) -> None:
        """The gaze left ``target`` at ``t``."""
        self.left_ms[target] = t

    def __call__(self, t: float, frame: int, current: int) -> int:
        config, social, rng = self.config, self.config.social, self.rng
        visible = self.cues.visible[frame]
        tired = config.fatigue.tiredness(t, self.stimulus_ms) if social.fatigue.enabled else 0.0
        noise = config.fatigue.noise_share(config.noise_share, tired)
        u_noise, u_head, u_stay, u_random, u_speaker, u_motion = rng.random(6)
        if not visible.any() or u_noise < noise:
            return NOTHING
        if current != NOTHING:
            head = int(self.cues.head_target[frame, current])
            if social.head_following.enabled and head != NOTHING and visible[head]:
                if u_head < social.head_following.probability:
                    return head
            if visible[current] and u_stay < config.inertia:
                return current
        candidates = visible.copy()
        if current != NOTHING and candidates.sum() > 1:
            candidates[current] = False
        if u_random < social.fatigue.random_share * tired:
            return self._pick(candidates, np.ones(len(candidates)))
        weight = self.weight.copy()
        ior = social.inhibition_of_return
        if ior.enabled:
            weight *= 1.0 - ior.depth * np.exp(-(t - self.left_ms) / ior.time_constant_ms)
        # A preference is for a kind of target, not for a shift: the current speaker (or mover) stays a candidate.
        speakers = visible & self.cues.talking[frame]
        if speakers.any() and u_speaker < self.traits.speaker_preference:
            return self._pick(speakers, weight)
        movers = visible & (self.cues.moving[frame] | self.cues.waving[frame])
        if movers.any() and u_motion < self.traits.motion_preference:
            return self._pick(movers, weight)
        return self._pick(candidates, weight)

    def _pick(self, among: np.ndarray, weight: np.ndarray) -> int:
        p = np.where(among, np.maximum(weight, 1e-6), 0.0)
        return int(self.rng.choice(len(p), p=p / p.sum()))
