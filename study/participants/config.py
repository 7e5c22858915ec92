"""Protocol sections ``experiments.<e>.participants``: simulated participants, or recorded files.

Defaults are the paper's (section 3.1.4): 15 participants per experiment; the
screen group is 9 men and 6 women aged 25.4 +- 3.14 years, the VR group is
aged 24.0 +- 0.65 years (the paper gives no sex split for it).

The simulator's defaults are calibrated so that its *oracle ceiling* (the share
of kept frames on which a participant looks at the frame's majority target,
over 15 participants) lies near the paper's training accuracies: about 67% on
the screen and about 75% in VR. Fewer participants raise the ceiling (a
majority of 4 agrees with itself more often than a majority of 15).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from study._config import InputDir, InputFile, PerExperiment, StrictModel
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.participants.social_config import SocialAttentionConfig, VRSocialAttentionConfig

ParticipantId = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=40)]
Share = Annotated[float, Field(ge=0.0, le=1.0)]


class RecordedFile(StrictModel):
    """One participant's recording, copied into the stage's ``raw/`` folder and ingested."""

    id: ParticipantId = Field(description="Participant id, used in participants.csv, qc.csv and the dataset.")
    path: InputFile = Field(
        description="The recording: an EyeLink ASC file, a Tobii Pro Lab or Titta TSV, a PsychoPy ioHub HDF5, a "
        "Pupil Player export's gaze_positions.csv, an SMI BeGaze text export or the plain gaze CSV (screen; told "
        "apart by suffix and header, docs/formats.md), or a headset CSV with or without eye gaze (VR)."
    )
    sex: Literal["m", "f"] | None = Field(None, description="Optional metadata: m or f.")
    age_y: Annotated[float, Field(gt=0, lt=130)] | None = Field(None, description="Optional metadata: age in years.")
    onset_s: float = Field(
        0.0,
        description="VR only: the headset clock time (s) at which the 3D animation started; "
        "0 when the CSV's timestamps count from the start of the animation. The screen "
        "experiment is aligned on the recording's frame-sync messages instead.",
    )


class GroupConfig(StrictModel):
    """Metadata of the simulated group: sex split and age distribution.

    Ages are whole years drawn so that the group's sample mean and standard
    deviation (ddof=1) match ``age_mean_y`` and ``age_sd_y`` to the precision the
    paper reports them (0.1 and 0.01 years); when no set of whole years can (a
    tiny group), ages with two decimals are used instead.
    """

    men_share: Share | None = Field(
        description="Share of men (rounded to whole people); null when the paper does not report the split."
    )
    age_mean_y: PositiveFloat = Field(description="Sample mean age in years.")
    age_sd_y: NonNegativeFloat = Field(description="Sample standard deviation of age in years (ddof=1).")


def _screen_group() -> GroupConfig:
    # Paper section 3.1.4: 9 men and 6 women, 25.4 +- 3.14 years.
    return GroupConfig(men_share=0.6, age_mean_y=25.4, age_sd_y=3.14)


def _vr_group() -> GroupConfig:
    # Paper section 3.1.4: 24.0 +- 0.65 years; sex not reported.
    return GroupConfig(men_share=None, age_mean_y=24.0, age_sd_y=0.65)


class SalienceWeights(StrictModel):
    """Weights of the latent attention model: how much each cue adds to a target's log-salience.

    A target's salience on a frame is the weighted sum of its cues (all 0/1
    except ``proximity``, ``centrality`` and ``pointed_at``); a participant picks
    the next target with probability proportional to ``exp(salience / temperature)``.
    Keys that do not apply to an experiment are ignored (``crossed_arms`` and
    ``conversation`` exist only in VR, ``box`` only on the screen).
    """

    talking: float = Field(2.2, description="The person is talking.")
    waving: float = Field(1.6, description="The person is waving.")
    pointing: float = Field(0.6, description="The person is pointing (at the box on the screen, at a person in VR).")
    pointed_at: float = Field(1.0, description="Per person pointing at this target (the box on the screen).")
    moving: float = Field(1.8, description="The person is entering, leaving or moving.")
    crossed_arms: float = Field(0.3, description="VR: the person stands with crossed arms.")
    conversation: float = Field(1.2, description="VR: the person is in a conversation.")
    proximity: float = Field(0.6, description="Times nearness: 1 at the near distance, 0 at the far one.")
    centrality: float = Field(0.5, description="Times 1 - |angle| / 90 deg: people in front draw the eye.")
    box: float = Field(-0.6, description="Screen: baseline salience of the stationary box.")


class Fatigue(StrictModel):
    """Participants tire towards the end of the stimulus (the paper's did, in the last minute: section 6).

    The tiredness rises linearly from 0, ``last_s`` before the end, to 1 at the end
    (:meth:`tiredness`), and scales the noise share and the salience model's temperature
    by up to ``noise`` and ``temperature``.
    """

    last_s: NonNegativeFloat = Field(60.0, description="Seconds before the end that tiring starts (0: never).")
    temperature: PositiveFloat = Field(1.6, description="Temperature factor at the very end of the stimulus.")
    noise: PositiveFloat = Field(3.0, description="Noise-share factor at the very end of the stimulus.")

    def tiredness(self, t_ms: float, stimulus_ms: float) -> float:
        """0 until ``last_s`` before the stimulus's end, then rising linearly to 1 at its end.

        Examples
        --------
        >>> Fatigue().tiredness(90_000.0, 120_000.0), Fatigue(last_s=0).tiredness(90_000.0, 120_000.0)
        (0.5, 0.0)
        """
        last_ms = self.last_s * 1000.0
        return float(np.clip((t_ms - (stimulus_ms - last_ms)) / last_ms, 0.0, 1.0)) if last_ms > 0 else 0.0

    def noise_share(self, share: float, tired: float) -> float:
        """The noise share ``share`` at tiredness ``tired`` (at most 1)."""
        return min(1.0, share * (1.0 + (self.noise - 1.0) * tired))


class AttentionConfig(StrictModel):
    """The latent attention model shared by both experiments.

    Each participant fixates a sequence of targets. A fixation (a head dwell in
    VR) lasts a gamma-distributed time; after it the participant stays on the
    same target with probability ``inertia`` or picks a target by salience
    (softmax at ``temperature``), or looks at nothing with probability
    ``noise_share`` (excluded later as noise, as the paper did). A sudden rise
    in a target's salience (someone starts talking, waving, entering) captures
    attention with probability ``capture_probability`` after a latency.

    ``model`` picks the generative model: ``salience`` (this per-cue salience
    softmax, kept to reproduce earlier runs) or ``social`` (the mechanisms of
    :mod:`study.participants.social`, configured under ``social``; it shares
    the fixation durations, inertia, noise share and fatigue keys here).
    """

    model: Literal["salience", "social"] = Field(
        "salience", description="salience (the per-cue salience softmax of earlier runs) or social (issue 29)."
    )
    social: SocialAttentionConfig = Field(
        default_factory=SocialAttentionConfig, description="The social model's mechanisms (model: social)."
    )
    weights: SalienceWeights = Field(default_factory=SalienceWeights)
    temperature: PositiveFloat = Field(
        0.92,
        description="Softmax temperature: larger means less agreement. 0.92 puts the screen group's oracle "
        "ceiling (15 participants) at about 67% (66.4-67.8% over simulation seeds), the paper's screen training "
        "accuracy.",
    )
    inertia: Share = Field(0.55, description="Probability of re-fixating the current target after a fixation.")
    fixation_mean_ms: PositiveFloat = Field(330.0, description="Mean fixation (dwell) duration.")
    fixation_shape: PositiveFloat = Field(
        3.0,
        description="Gamma shape of fixation durations (3 gives the right-skewed 150-700 ms spread of scene viewing).",
    )
    noise_share: Share = Field(0.03, description="Share of fixations that land on nothing.")
    capture_probability: Share = Field(0.7, description="Chance that a salience onset interrupts the current fixation.")
    capture_threshold: PositiveFloat = Field(
        1.0, description="Rise in log-salience between frames that counts as an onset."
    )
    capture_latency_ms: PositiveFloat = Field(
        200.0, description="Mean latency of a captured shift (saccadic reaction time)."
    )
    preference_sd: NonNegativeFloat = Field(
        0.4, description="Per participant and target: sd of a fixed additive salience bias (personal preferences)."
    )
    weight_sd: NonNegativeFloat = Field(
        0.25, description="Per participant: sd of a log-normal factor on each cue weight."
    )
    fatigue: Fatigue = Field(
        default_factory=Fatigue,
        description="Tiring over the stimulus's last minute: a higher temperature and noise share.",
    )


class Interruptions(StrictModel):
    """A device's recurring losses of signal: a Poisson number a minute, each of a log-normal duration."""

    per_min: NonNegativeFloat = Field(description="Mean number a minute.")
    median_ms: PositiveFloat = Field(description="Median duration (log-normal).")


class ScreenSimulationConfig(StrictModel):
    """Simulated EyeLink 1000 Plus recordings (monocular, left eye, 1000 Hz, ASC)."""

    attention: AttentionConfig = Field(default_factory=AttentionConfig)
    rate_hz: Literal[1000] = Field(1000, description="Sampling rate; the paper recorded at 1000 Hz.")
    calibration_offset_sd_px: NonNegativeFloat = Field(
        12.0, description="Per participant: sd of a constant x/y calibration error (about 0.3 deg)."
    )
    fixation_spread: NonNegativeFloat = Field(
        0.3, description="Sd of a fixation's landing point inside a target's box, as a share of the half-size."
    )
    tremor_px: NonNegativeFloat = Field(2.0, description="Sd of fixational jitter per sample.")
    blinks: Interruptions = Field(
        default_factory=lambda: Interruptions(per_min=12.0, median_ms=120.0),
        description="Blinks: 12 a minute (video viewing), 120 ms median.",
    )
    tracking_losses: Interruptions = Field(
        default_factory=lambda: Interruptions(per_min=0.8, median_ms=150.0),
        description="Short losses of the corneal reflection (positions missing, pupil kept): 0.8 a minute, "
        "150 ms median.",
    )
    offscreen_share: Share = Field(0.3, description="Share of looks-at-nothing that leave the screen.")
    lead_in_s: NonNegativeFloat = Field(1.5, description="Recording before the first video frame (central fixation).")
    lead_out_s: NonNegativeFloat = Field(0.5, description="Recording after the last video frame.")
    video_name: str = Field("animation_2d.mp4", description="Video file named in the VFRAME messages.")


class VRAttentionConfig(AttentionConfig):
    """The attention model of the VR experiment, where participants turn their heads to look.

    Head turns are slower and rarer than eye fixations: dwells of about 0.8 s
    and a slower reaction. Temperature 0.6 with inertia 0.4 and capture 0.9
    puts the VR group's oracle ceiling (15 participants) at about 75% (74-76%
    over simulation seeds), the paper's VR training accuracy.
    """

    # Both models' keys, the social model's section, then the salience model's own keys.
    inertia: Share = Field(0.4, description="Probability of staying on the current person after a dwell.")
    fixation_mean_ms: PositiveFloat = Field(800.0, description="Mean head dwell duration.")
    social: VRSocialAttentionConfig = Field(
        default_factory=VRSocialAttentionConfig, description="The social model's mechanisms (model: social)."
    )
    temperature: PositiveFloat = Field(0.6, description="Softmax temperature: larger means less agreement.")
    capture_probability: Share = Field(0.9, description="Chance that a salience onset interrupts the current dwell.")
    capture_latency_ms: PositiveFloat = Field(300.0, description="Mean latency of a captured head turn.")


class VRSimulationConfig(StrictModel):
    """Simulated Oculus Quest 1 head orientation (CSV at about 72 Hz).

    The headset has no eye tracker, so participants turned their heads to look
    (paper section 6): the head yaw points at the chosen person, with a small
    per-look error and a per-participant yaw-zero offset.
    """

    attention: VRAttentionConfig = Field(default_factory=VRAttentionConfig)
    rate_hz: Annotated[float, Field(gt=0, le=2000)] = Field(72.0, description="Quest 1 native rate.")
    jitter_ms: NonNegativeFloat = Field(1.5, description="Sd of the sample-interval jitter.")
    drop_share: Share = Field(0.01, description="Share of single samples dropped.")
    gaps: Interruptions = Field(
        default_factory=lambda: Interruptions(per_min=0.5, median_ms=200.0),
        description="Longer logging gaps: 0.5 a minute, 200 ms median.",
    )
    yaw_offset_sd_deg: NonNegativeFloat = Field(3.0, description="Per participant: sd of the headset's yaw zero.")
    look_error_sd_deg: NonNegativeFloat = Field(
        4.0, description="Per look: sd of where the head ends up around the target."
    )
    head_noise_deg: NonNegativeFloat = Field(0.4, description="Sd of sample-to-sample head tremor.")
    lead_in_s: NonNegativeFloat = Field(
        0.0, description="Recording before the animation starts (timestamps still count from it)."
    )
    lead_out_s: NonNegativeFloat = Field(0.5, description="Recording after the animation ends.")


class _ParticipantsSection(StrictModel):
    """Who watched the stimulus: simulated participants, or recorded files (either experiment).

    ``source: simulate`` writes ``count`` simulated recordings in the devices'
    own formats into ``raw/``; ``source: recorded`` copies the listed files
    (``files``) or every file of ``folder`` that matches ``pattern`` (ids from
    the file names) into ``raw/``. Either way every file is read back through
    :mod:`study.ingest`.
    """

    source: Literal["simulate", "recorded"] = Field("simulate", description="simulate or recorded.")
    count: Annotated[int, Field(gt=0, le=1000)] = Field(
        15, description="Number of simulated participants (the paper had 15 per experiment)."
    )
    files: list[RecordedFile] = Field(default_factory=list, description="Recorded files with ids and metadata.")
    folder: InputDir | None = Field(None, description="A folder of recordings (instead of files).")
    pattern: str = Field("*", description="Glob of recordings in folder; each file's stem is its participant id.")

    @model_validator(mode="after")
    def _check_source(self) -> _ParticipantsSection:
        if self.source == "recorded":
            if not self.files and self.folder is None:
                raise ValueError("source recorded needs files or folder")
            if self.files and self.folder is not None:
                raise ValueError("give files or folder, not both")
            ids = [f.id for f in self.files]
            if len(set(ids)) != len(ids):
                raise ValueError(f"files: participant ids must be unique, got {sorted(ids)}")
        elif self.files or self.folder is not None:
            raise ValueError("files and folder apply to source recorded only")
        return self


class ScreenParticipantsConfig(_ParticipantsSection):
    """Participants of the screen experiment (EyeLink ASC recordings)."""

    pattern: str = Field(
        "*.asc",
        description="Glob of recordings in folder; each file's stem is its participant id (*.csv for plain gaze CSVs).",
    )
    group: GroupConfig = Field(default_factory=_screen_group, description="Metadata of simulated participants.")
    simulation: ScreenSimulationConfig = Field(default_factory=ScreenSimulationConfig)


class VRParticipantsConfig(_ParticipantsSection):
    """Participants of the VR experiment (Oculus Quest head-orientation CSV)."""

    pattern: str = Field("*.csv", description="Glob of recordings in folder; each file's stem is its participant id.")
    group: GroupConfig = Field(default_factory=_vr_group, description="Metadata of simulated participants.")
    simulation: VRSimulationConfig = Field(default_factory=VRSimulationConfig)


class ExperimentParticipants(StrictModel):
    """One experiment's part of the participants stage: who took part, and how their files are read."""

    participants: ScreenParticipantsConfig | VRParticipantsConfig
    ingest: ScreenIngestConfig | VRIngestConfig


class ParticipantsConfig(PerExperiment):
    """The participants stage's slice: ``experiments.<e>.participants`` and ``.ingest`` per experiment."""

    screen: ExperimentParticipants | None = None
    vr: ExperimentParticipants | None = None

    def sections(self) -> list[tuple[str, ExperimentParticipants]]:
        """The configured experiments as (name, section) pairs, screen first: :meth:`items`, typed."""
        return [(name, section) for name, section in self.items() if isinstance(section, ExperimentParticipants)]
