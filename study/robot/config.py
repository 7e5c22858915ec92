"""Protocol section for the simulated Nao and its evaluation videos (paper section 3.2.3).

Owned by the robot issue; this is the foundation's first version.
"""

from __future__ import annotations

from pydantic import PositiveFloat, PositiveInt

from study._config import StrictModel


class RobotConfig(StrictModel):
    """The evaluation scenario, the gaze controller and the rendering."""

    duration_s: PositiveFloat = 120.0
    fps: PositiveInt = 24
    width_px: PositiveInt = 640
    height_px: PositiveInt = 480
