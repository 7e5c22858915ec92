"""Protocol sections for ingestion: framing and gaze labelling thresholds.

Owned by the participants issue; this is the foundation's first version.
"""

from __future__ import annotations

from study._config import StrictModel


class ScreenIngestConfig(StrictModel):
    """Eye-tracker ingestion settings; defaults are the paper's."""


class VRIngestConfig(StrictModel):
    """Headset ingestion settings; defaults are the paper's."""
