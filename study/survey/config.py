"""Protocol section for the questionnaire (paper section 3.2.3, Table 1).

Owned by the survey issue; this is the foundation's first version.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from study._config import RelativePath, StrictModel


class RespondentsConfig(StrictModel):
    """How many respondents of each knowledge group (the paper: 12 experts, 24 novices)."""

    experts: Annotated[int, Field(ge=0)] = 12
    novices: Annotated[int, Field(ge=0)] = 24


class SurveyConfig(StrictModel):
    """The instrument, the respondents and where answers are stored."""

    questionnaire: RelativePath = Field(
        default=RelativePath("../questionnaires/nao_gaze_evaluation.yaml"),
        description="Instrument definition, relative to the protocol file.",
    )
    respondents: RespondentsConfig = Field(default_factory=RespondentsConfig)
