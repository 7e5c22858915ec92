"""Protocol sections ``experiments.<e>.stimuli``: how each experiment's clip is rendered.

Every default is the paper's value (section 3.1: a 1920 x 1080 screen clip at the
schedule's 24 fps; a VR clip at the 0.04 s step, here 25 fps) or a documented choice
where the paper gives none (the VR clip's size and projection, the encoder's settings).
The frame rate is never set here: it is the schedule's, so that frame k of the clip is
frame k of the schedule.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from study._config import PerExperiment, StrictModel
from study.schedule.config import ScreenScheduleConfig, VRScheduleConfig

Preset = Literal["ultrafast", "superfast", "veryfast", "faster", "fast", "medium"]


class _StimuliSection(StrictModel):
    render: bool = Field(
        True,
        description="Render and encode the clip. false writes the areas of interest and the speech timeline "
        "only (what labelling and the simulator need), without the video.",
    )
    voices: bool = Field(True, description="Mix the people's voices (espeak-ng) into an AAC track.")
    multisamples: Annotated[int, Field(ge=0, le=16)] = Field(
        0, description="Multisample anti-aliasing of each rendered view (MuJoCo's default is 4; about 3x slower)."
    )
    shadows: bool = Field(False, description="Render shadows (MuJoCo's default; several times slower with OSMesa).")
    crf: Annotated[int, Field(ge=0, le=51)] = Field(20, description="x264 quality (lower is better).")
    preset: Preset = Field(
        "superfast",
        description="x264 speed preset. superfast: a sixth less encoding time than veryfast at the same quality "
        "for these flat-shaded frames (PSNR 43 dB at crf 20), in files about twice as large (5 MB a minute at 1080p).",
    )


class ScreenStimuliConfig(_StimuliSection):
    """The 2D clip shown on the eye tracker's display (section 3.1.1).

    The clip's camera is the schedule's (:func:`study.schedule.project_to_screen`): the
    horizontal position is linear in the angle over ``field_of_view_deg`` and the vertical
    one follows a pinhole of ``focal_px`` at ``eye_height_m`` (a cylindrical panorama), so
    the areas of interest, the schedule's angles and the picture agree. ``width_px`` and
    ``height_px`` are the video's size; the areas of interest are always in the display's
    pixels (the schedule's ``frame_width_px`` x ``frame_height_px``), where the tracker
    reports gaze.
    """

    width_px: Annotated[int, Field(ge=16, le=7680, multiple_of=2)] | None = Field(
        None, description="Video width (even); default: the schedule's frame_width_px (the paper: 1920)."
    )
    height_px: Annotated[int, Field(ge=16, le=4320, multiple_of=2)] | None = Field(
        None, description="Video height (even); default: the schedule's frame_height_px (the paper: 1080)."
    )


class VRStimuliConfig(_StimuliSection):
    """The 360-degree clip played in the headset (section 3.1.2).

    A monoscopic equirectangular video (2:1): people enter from 90 degrees, at the edge of
    a 180-degree video, and a participant may turn anywhere, so the whole sphere is shown.
    """

    width_px: Annotated[int, Field(ge=32, le=8192, multiple_of=4)] = Field(
        2880, description="Video width; the height is half of it (equirectangular, 360 x 180 degrees)."
    )
    eye_height_m: Annotated[float, Field(gt=0, le=3)] = Field(
        1.2, description="Height of the viewer's eyes above the floor (seated, as with the Quest 1)."
    )

    @property
    def height_px(self) -> int:
        return self.width_px // 2


class ScreenStimuli(StrictModel):
    """The screen experiment's part of the stimuli stage: its schedule's settings (the camera) and its clip's."""

    schedule: ScreenScheduleConfig
    stimuli: ScreenStimuliConfig


class VRStimuli(StrictModel):
    """The VR experiment's part of the stimuli stage: its schedule's settings and its clip's."""

    schedule: VRScheduleConfig
    stimuli: VRStimuliConfig


class StimuliConfig(PerExperiment):
    """The stimuli stage's slice: each configured experiment's schedule and ``stimuli`` sections."""

    screen: ScreenStimuli | None = None
    vr: VRStimuli | None = None
