"""Protocol sections for the stimulus schedules (paper sections 3.1.1 and 3.1.2)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, PositiveFloat, PositiveInt, model_validator

from study._config import StrictModel

Angle = Annotated[float, Field(ge=-180, le=180)]


class ScreenScheduleConfig(StrictModel):
    """The 2D animation watched on a screen with an eye tracker (section 3.1.1).

    Defaults are the paper's: four people at -60, -30, 30 and 60 degrees and a
    box at 0 degrees, 128 scenarios of 5 s (64 with 3 people, 32 with 2 and 32
    with 4), entries and exits at 5 + 10 n s, activity changes at 10 n s, 24 fps
    on a 1920 x 1080 frame.
    """

    fps: PositiveFloat = 24.0
    scenario_s: PositiveFloat = 5.0
    scenarios_by_people: dict[Annotated[int, Field(ge=1, le=4)], Annotated[int, Field(ge=0)]] = Field(
        default_factory=lambda: {2: 32, 3: 64, 4: 32},
        description="How many scenarios show each number of people.",
    )
    n_frames: PositiveInt | None = Field(
        default=None,
        description="Trim the clip to this many frames (the paper's clip has 15342 "
        "frames, 18 fewer than 128 x 5 s x 24 fps); default: the full length.",
    )
    person_angles_deg: list[Angle] = Field(default_factory=lambda: [-60.0, -30.0, 30.0, 60.0])
    box_angle_deg: Angle = 0.0
    near_m: PositiveFloat = 1.5
    far_m: PositiveFloat = 3.0
    slow_walk_s: PositiveFloat = Field(2.0, description="Duration of a slow entry or exit.")
    fast_walk_s: PositiveFloat = Field(1.0, description="Duration of a fast entry or exit.")
    frame_width_px: PositiveInt = 1920
    frame_height_px: PositiveInt = 1080

    @model_validator(mode="after")
    def _check(self) -> "ScreenScheduleConfig":
        if len(self.person_angles_deg) != 4:
            raise ValueError("person_angles_deg: the screen layout has 4 people")
        if self.far_m <= self.near_m:
            raise ValueError("far_m must be larger than near_m")
        if max(self.slow_walk_s, self.fast_walk_s) > self.scenario_s:
            raise ValueError("an entry or exit must fit inside one scenario (slow_walk_s <= scenario_s)")
        if sum(self.scenarios_by_people.values()) == 0:
            raise ValueError("scenarios_by_people: at least one scenario is needed")
        return self


class VRScheduleConfig(StrictModel):
    """The 3D animation watched in a VR headset (section 3.1.2).

    Defaults are the paper's: up to three people at -45, 0 and 45 degrees, near
    or far; 20 standing permutations (12 with 2 people, 8 with 3) x 6
    situations = 120 situations of 5 s, sampled every 0.04 s.
    """

    step_s: PositiveFloat = 0.04
    situation_s: PositiveFloat = 5.0
    situations_per_permutation: PositiveInt = 6
    permutations: PositiveInt | None = Field(
        default=None,
        description="Use only the first N of the 20 standing permutations (demo protocols); default all.",
    )
    person_angles_deg: list[Angle] = Field(default_factory=lambda: [-45.0, 0.0, 45.0])
    near_m: PositiveFloat = 1.5
    far_m: PositiveFloat = 3.0
    move_offset_deg: PositiveFloat = Field(10.0, description="How far a person moving left or right shifts.")
    move_forward_m: PositiveFloat = Field(0.75, description="How far a person moving forward comes closer.")

    @model_validator(mode="after")
    def _check(self) -> "VRScheduleConfig":
        if len(self.person_angles_deg) != 3:
            raise ValueError("person_angles_deg: the VR layout has 3 people")
        if self.far_m <= self.near_m:
            raise ValueError("far_m must be larger than near_m")
        if self.permutations is not None and self.permutations > 20:
            raise ValueError("permutations: there are 20 standing permutations")
        return self
