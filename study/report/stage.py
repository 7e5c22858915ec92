"""The report stage: ``index.html`` and its assets from every stage's folder."""

from __future__ import annotations

from study.context import StageContext
from study.report.build import build_report
from study.report.config import ReportConfig
from study.report.files import INDEX

__all__ = ["run"]


def run(config: ReportConfig, ctx: StageContext) -> str:
    """The report stage: ``index.html`` and its assets from every stage's folder.

    Parameters
    ----------
    config : ReportConfig
        The report's options, the study's facts and every earlier stage's slice.
    ctx : StageContext
        ``ctx.inputs`` holds every upstream stage's folder; the page goes to
        ``ctx.output`` (the runner publishes it as ``reports/<protocol name>/``).

    Returns
    -------
    str
        What the page holds: sections, tables and videos.
    """
    with ctx.progress.task("report: tables, plots and page") as task:
        sections = build_report(config, ctx.inputs, ctx.output)
        task.advance()
    n_tables = sum(len(s.tables) + len(s.beyond_paper) for s in sections)
    n_videos = sum(len(s.videos) for s in sections)
    return f"{INDEX}: {len(sections)} sections, {n_tables} tables, {n_videos} videos"
