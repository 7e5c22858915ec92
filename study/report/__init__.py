"""The HTML study report: every stage's results in one self-contained folder.

Stage function :func:`run` writes ``reports/<protocol name>/index.html`` with
``assets/`` (stylesheet, figures, plots, the robot videos) and ``tables/``
(every table of the page as CSV) beside it; the folder opens from disk, with
no network. ``study report A.yaml [B.yaml ...]`` (:func:`build_reports`)
rebuilds one protocol's report from its completed run, or builds a
comparison page of several protocols' runs.
"""

from __future__ import annotations

from typing import Any

from study._lazy import lazy_exports
from study.report.config import ReportConfig

# Public names and where they live, imported on first use: loading a protocol
# imports this package (for its config module) and must stay fast.
_EXPORTS = {
    "Table": "study.report.tables",
    "build_report": "study.report.build",
    "error_half_widths": "study.report.plots",
    "html_table": "study.report.tables",
    "package_versions": "study.report.build",
    "point_plots": "study.report.plots",
    "protocol_hashes": "study.report.build",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted([*_EXPORTS, "ReportConfig", "build_reports", "run"])


def run(config: dict[str, Any], ctx: Any) -> str:
    """The report stage: ``index.html`` and its assets from every stage's folder.

    Parameters
    ----------
    config : dict
        ``{"report": ReportConfig, "protocol": Protocol}``.
    ctx : study.runner.StageContext
        ``ctx.inputs`` holds every upstream stage's folder; the page goes to ``ctx.output``
        (the runner renames it to ``reports/<protocol name>/``).

    Returns
    -------
    str
        The report's final path and what it holds.
    """
    from study.report.build import build_report

    protocol = config["protocol"]
    with ctx.progress.task("report: tables, plots and page") as task:
        sections = build_report(protocol, ctx.inputs, ctx.output, config["report"])
        task.advance()
    n_tables = sum(len(s.tables) + len(s.beyond_paper) for s in sections)
    n_videos = sum(len(s.videos) for s in sections)
    return f"{protocol.report_dir / 'index.html'} ({len(sections)} sections, {n_tables} tables, {n_videos} videos)"


def build_reports(protocol_paths):
    """See :func:`study.report.cli.build_reports`."""
    from study.report.cli import build_reports as _build

    return _build(protocol_paths)
