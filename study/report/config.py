"""Protocol section for the HTML study report.

Owned by the analysis issue; this is the foundation's first version.
"""

from __future__ import annotations

from study._config import StrictModel


class ReportConfig(StrictModel):
    """What the report shows."""

    title: str | None = None
