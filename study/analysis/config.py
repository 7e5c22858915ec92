"""Protocol section for the statistical analysis (paper section 4.4, Table 2).

The protocol only points to an analysis plan; the plan (``analysis/*.yaml``)
declares the factors, dependent variables, tests and corrections, so that the
analysis is written down before the data come in and the protocol stays the
one place that says which plan a study uses.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator

from study._config import RelativePath, StrictModel
from study.analysis.plan import load_plan
from study.resources import PAPER_PLAN


class AnalysisConfig(StrictModel):
    """Which analysis plan to run over the responses."""

    plan: RelativePath = Field(
        default=PAPER_PLAN,
        description="Analysis plan (YAML), relative to the protocol file; default: the paper's, "
        "analysis/paper.yaml, bundled with the package. It is checked when the protocol is loaded.",
    )

    @field_validator("plan")
    @classmethod
    def _valid_plan(cls, value: Path) -> Path:
        if not value.is_absolute():
            # Only a section built without the protocol's folder (a test, a default)
            # can get here; its file is checked by the stage.
            return value
        if not value.is_file():
            raise ValueError(f"file not found: {value}")
        # A malformed plan raises ProtocolError naming the plan's own file and line.
        load_plan(value)
        return value
