"""The files the report stage publishes.

The runner renames the stage's folder into ``reports/<protocol name>/``; the
page opens from disk with everything it links beside it.
"""

from __future__ import annotations

from study.context import Published

__all__ = ["ASSETS", "INDEX", "PUBLISHES", "TABLES"]

INDEX = "index.html"
ASSETS = "assets"
TABLES = "tables"

PUBLISHES = (
    Published(
        INDEX,
        "the study report: every stage's results, each section saying whether its data were "
        "simulated or recorded, and the provenance",
    ),
    Published(
        f"{ASSETS}/",
        "the stylesheet, the questionnaire's point plots, the train stage's figures and the robot's videos",
    ),
    Published(f"{TABLES}/", "every table of the page as CSV"),
)
