"""Protocol section for the statistical analysis (paper section 4.4, Table 2).

Owned by the analysis issue; this is the foundation's first version.
"""

from __future__ import annotations

from pydantic import Field

from study._config import RelativePath, StrictModel


class AnalysisConfig(StrictModel):
    """Which analysis plan to run over the responses."""

    plan: RelativePath = Field(
        default=RelativePath("../analysis/paper.yaml"),
        description="Analysis plan, relative to the protocol file.",
    )
