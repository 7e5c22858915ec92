"""Protocol sections ``experiments.<e>.ingest``: framing and gaze-labelling settings.

Defaults are the paper's where it gives a value, and documented choices where
it is silent (section 3.2 only says that targets were found "by defining
limitations for the x and y values" on the screen and "based on the amount of
rotation angle of the VR glasses" in VR).
"""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, field_validator

from study._config import InputFile, StrictModel

GRADES = ("GOOD", "FAIR", "POOR")
"""SR Research's validation grades, best first.

The EyeLink host grades each eye's validation from its average and worst point
error (SR Research support FAQ "What determines whether a validation is GOOD,
FAIR or POOR?", https://www.sr-research.com/support/thread-244.html): GOOD
average < 1.0 deg and worst < 1.5 deg; FAIR average 1.0-1.5 deg or worst
1.5-2.0 deg; POOR average > 1.5 deg or worst > 2.0 deg. SR Research suggest
aiming for an average below 0.5 deg and a worst point below 1.0 deg with
healthy adults. The thresholds are :data:`GOOD_BELOW_DEG` and
:data:`POOR_ABOVE_DEG`; :func:`validation_grade` applies them.
"""
GOOD_BELOW_DEG = (1.0, 1.5)
"""A validation is GOOD when its average and its worst point error are both below these (deg; SR Research)."""
POOR_ABOVE_DEG = (1.5, 2.0)
"""A validation is POOR when its average or its worst point error is above these (deg; SR Research)."""


def validation_grade(error_avg_deg: float, error_max_deg: float) -> str:
    """SR Research's grade of a validation from its average and worst point error (see :data:`GRADES`).

    Parameters
    ----------
    error_avg_deg, error_max_deg : float
        The validation's average and worst point error, in degrees.

    Returns
    -------
    str
        ``GOOD``, ``FAIR`` or ``POOR``.

    Examples
    --------
    >>> validation_grade(0.82, 1.65), validation_grade(0.4, 0.9), validation_grade(1.2, 2.4)
    ('FAIR', 'GOOD', 'POOR')
    """
    if error_avg_deg > POOR_ABOVE_DEG[0] or error_max_deg > POOR_ABOVE_DEG[1]:
        return "POOR"
    if error_avg_deg < GOOD_BELOW_DEG[0] and error_max_deg < GOOD_BELOW_DEG[1]:
        return "GOOD"
    return "FAIR"


def grade_thresholds_text() -> str:
    """The thresholds of :func:`validation_grade` in words, as the report quotes them.

    Examples
    --------
    >>> for part in grade_thresholds_text().split(", "):
    ...     print(part)
    SR Research grades a validation GOOD below 1.0 deg average and 1.5 deg worst point error
    POOR above 1.5 deg or 2.0 deg
    """
    (good_avg, good_max), (poor_avg, poor_max) = GOOD_BELOW_DEG, POOR_ABOVE_DEG
    return (
        f"SR Research grades a validation GOOD below {good_avg:.1f} deg average and {good_max:.1f} deg worst point "
        f"error, POOR above {poor_avg:.1f} deg or {poor_max:.1f} deg"
    )


class EventDetectionConfig(StrictModel):
    """Offline event detection (:mod:`study.ingest.events`): the method and its thresholds.

    The defaults: Salvucci & Goldberg (2000, "Identifying fixations and saccades in eye-tracking
    protocols", ETRA) give I-VT a point-to-point velocity threshold and I-DT a dispersion threshold of
    about 1 deg of visual angle (0.5 to 1 deg) with a minimum duration of 100 to 200 ms; Komogortsev et
    al. (2010, "Standardization of automated analyses of oculomotor fixation and saccadic behaviors",
    IEEE Trans. Biomed. Eng. 57, 2635-2645) found I-VT's fixation and saccade measures closest to the
    stimulus's at thresholds of about 20 to 30 deg/s, and I-DT's at dispersions near 1 deg; Olsen (2012,
    "The Tobii I-VT fixation filter", Tobii Technology) takes 30 deg/s over a 20 ms window, and EyeLink's
    own parser 30 deg/s. 30 deg/s over 20 ms, 1.0 deg and 100 ms are those values (on the real EyeLink
    fixtures 30 deg/s agrees with EyeLink's fixations better than 20: benchmarks/event_agreement.py).
    REMoDNaV's pursuit threshold is its authors' default (Dar, Wagner & Hanke 2021, 2 deg/s).
    """

    method: Literal["ivt", "idt", "remodnav"] = Field(
        "ivt",
        description="ivt: velocity threshold; idt: dispersion threshold (fixations only); remodnav: adaptive "
        "saccades, post-saccadic oscillations and smooth pursuit (Dar, Wagner & Hanke 2021).",
    )
    velocity_threshold_deg_s: PositiveFloat = Field(
        30.0,
        description="I-VT: a sample slower than this (deg/s) is a fixation sample (Komogortsev et al. 2010; "
        "Olsen 2012).",
    )
    velocity_window_ms: PositiveFloat = Field(
        20.0,
        description="I-VT: a sample's velocity is taken over this window centred on it (Olsen 2012, The Tobii I-VT "
        "fixation filter: 20 ms), so that the sample-to-sample noise of a fixation does not break it.",
    )
    dispersion_threshold_deg: PositiveFloat = Field(
        1.0, description="I-DT: the largest (max x - min x) + (max y - min y) of a fixation (Salvucci & Goldberg 2000)."
    )
    min_fixation_ms: PositiveFloat = Field(100.0, description="The shortest fixation (ms): I-VT, I-DT and REMoDNaV.")
    pursuit_velocity_threshold_deg_s: PositiveFloat = Field(
        2.0, description="REMoDNaV: a slow movement above this (deg/s) is pursuit, below it fixation (its default)."
    )


class VRExcludeConfig(StrictModel):
    """Declared exclusion rules of the VR experiment (the headset has no calibration to judge).

    A participant is excluded by the first rule that applies (``max_precision_rms_deg``,
    ``max_data_loss_share``, ``min_kept_share``); unset rules (null) exclude nobody. The
    data-quality rules judge an eye-tracked headset's gaze in the world
    (:mod:`study.ingest.world_gaze`); a head-only log has no such columns and is kept by them.
    Excluded participants stay in ``qc.csv`` and ``participants.csv`` with the rule in their
    ``excluded`` column; their frames never reach the dataset.
    """

    max_precision_rms_deg: PositiveFloat | None = Field(
        None,
        description="Exclude a participant whose RMS sample-to-sample precision inside fixations during the clip "
        "exceeds this (degrees; Holmqvist et al. 2012). A participant without a fixation to measure it in is kept.",
    )
    max_data_loss_share: Annotated[float, Field(ge=0.0, le=1.0)] | None = Field(
        None,
        description="Exclude a participant whose share of the clip's expected samples without valid gaze (lost, "
        "blinking or never written) exceeds this.",
    )
    min_kept_share: Annotated[float, Field(ge=0.0, le=1.0)] | None = Field(
        None,
        description="Exclude a participant whose share of kept (labelled) frames is below this "
        "(data loss: blinks, tracking loss, off-screen or logging gaps, and looks at nothing).",
    )


class ScreenExcludeConfig(VRExcludeConfig):
    """Declared exclusion rules of the screen experiment, on the calibration quality and the data loss.

    The rules are tried in this order and the first that applies names the
    exclusion: ``require_validation``, ``validation``, ``max_avg_error_deg``,
    ``max_error_deg``, ``max_precision_rms_deg``, ``max_data_loss_share``,
    ``min_kept_share``. The validation rules judge each recorded eye's *last*
    validation in the file; a participant is excluded when any recorded eye
    fails. The data-quality rules judge the ``qc.csv`` columns of
    :mod:`study.ingest.quality` (Holmqvist et al. 2012) over the clip.
    """

    require_validation: bool = Field(
        False, description="Exclude a participant whose file holds no validation result for a recorded eye."
    )
    validation: Literal["FAIR", "POOR"] | None = Field(
        None,
        description="Exclude a participant whose last validation was graded this or worse "
        "(POOR: only POOR; FAIR: FAIR or POOR), as the EyeLink host graded it (GOOD, FAIR, POOR).",
    )
    max_avg_error_deg: PositiveFloat | None = Field(
        None, description="Exclude a participant whose last validation's average error exceeds this (degrees)."
    )
    max_error_deg: PositiveFloat | None = Field(
        None,
        description="Exclude a participant whose last validation's worst point error exceeds this (degrees).",
    )


class ScreenIngestConfig(StrictModel):
    """Eye-tracker ingestion: frame sync, 24 fps framing and box labelling."""

    screen_width_px: PositiveInt = Field(
        1920,
        description="Display width in the tracker's gaze coordinates; the 1920 x 1080 video "
        "is shown full screen, so gaze pixels are video pixels. Samples outside count as off-screen.",
    )
    screen_height_px: PositiveInt = Field(1080, description="Display height in gaze coordinates.")
    screen_size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (0.531, 0.299),
        description="Display width and height in metres (the BIDS export's StimulusPresentation.ScreenSize). "
        "The paper does not give them; the default is a 24-inch 16:9 display.",
    )
    screen_distance_m: PositiveFloat = Field(
        0.6,
        description="Eye-to-screen distance in metres (the BIDS export's StimulusPresentation.ScreenDistance). "
        "The paper does not give it; 0.6 m is the distance the box margin's degrees assume.",
    )
    frame_pattern: str | None = Field(
        None,
        description="Regular expression with a named group `frame` for labs that send their own "
        "frame messages; default: Data Viewer's `!V VFRAME <frame> <x> <y> <video>`.",
    )
    first_frame: int = Field(
        1,
        description="The frame number the frame-sync messages give the video's first frame "
        "(Data Viewer and Experiment Builder count from 1).",
    )
    video: str | None = Field(
        None, description="Use only frame-sync messages naming this video file (needed when they name several)."
    )
    box_margin_px: NonNegativeFloat = Field(
        20.0,
        description="A gaze point within this many pixels of a target's on-screen box looks at it. "
        "The paper gives no value; 20 px (about 0.5 deg at 60 cm on a 24-inch screen) covers the "
        "tracker's accuracy without letting neighbouring people's boxes touch.",
    )
    min_valid_samples: PositiveInt = Field(
        1,
        description="A frame needs at least this many valid samples (of its 42 or 41) to be kept; "
        "frames with fewer are dropped as missing and counted.",
    )
    exclude: ScreenExcludeConfig = Field(
        default_factory=ScreenExcludeConfig,
        description="Declared exclusions: who is left out of the analysis, on calibration quality and data loss.",
    )
    aois: InputFile | None = Field(
        None,
        description="A CSV of per-frame target boxes (frame, target, x_min_px, y_min_px, x_max_px, y_max_px; "
        "docs/formats.md) that replaces the schedule's boxes for labelling: for a video study did not render.",
    )
    events: EventDetectionConfig = Field(
        default_factory=EventDetectionConfig,
        description="Offline event detection: the fixations qc.csv's precision is measured in.",
    )

    @field_validator("frame_pattern")
    @classmethod
    def _pattern(cls, value: str | None) -> str | None:
        if value is None:
            return value
        try:
            compiled = re.compile(value)
        except re.error as error:
            raise ValueError(f"not a regular expression: {error}") from None
        if "frame" not in compiled.groupindex:
            raise ValueError("needs a named group (?P<frame>...)")
        return value


class VRIngestConfig(StrictModel):
    """Headset ingestion: 0.04 s resampling and yaw labelling.

    The time step is the schedule's (0.04 s by default, as the paper), so it is
    not repeated here.
    """

    tolerance_deg: PositiveFloat = Field(
        20.0,
        description="A time step looks at the present person whose angle is nearest the head yaw, "
        "if within this many degrees. The paper gives no value; people stand 45 deg apart, and "
        "20 deg keeps a head aimed between two of them (noise) apart from one aimed at either.",
    )
    max_gap_s: PositiveFloat = Field(
        0.25,
        description="Time steps inside a gap of dropped headset samples longer than this are "
        "excluded as missing rather than interpolated across.",
    )
    events: EventDetectionConfig = Field(
        default_factory=EventDetectionConfig,
        description="Offline event detection on an eye-tracked headset's gaze in the world (head movement "
        "compensated): the fixations that qc.csv's precision is measured in.",
    )
    exclude: VRExcludeConfig = Field(
        default_factory=VRExcludeConfig, description="Declared exclusions: who is left out of the analysis."
    )
