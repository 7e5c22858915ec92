"""Protocol sections for the participants: simulated, or recorded files to ingest.

Owned by the participants issue; this is the foundation's first version.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveInt

from study._config import StrictModel


class ParticipantsConfig(StrictModel):
    """Who watched the stimulus: simulated participants, or recorded files."""

    source: Literal["simulate", "recorded"] = "simulate"
    count: PositiveInt = Field(15, description="Number of simulated participants (the paper had 15 per experiment).")
