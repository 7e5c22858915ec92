"""Protocol section for the HTML study report."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from study._config import StrictModel


class ReportConfig(StrictModel):
    """What the report shows."""

    title: str | None = Field(None, description="Page title (default: the protocol's description, else its name).")
    error_bars: Literal["ci95", "se", "sd"] = Field(
        "ci95",
        description="Error bars of the questionnaire point plots: the 95% confidence interval of the mean "
        "(t-based, the default), the standard error, or the standard deviation (as Table 2 reports).",
    )
