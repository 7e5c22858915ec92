"""The report stage: ``index.html`` and its assets from every stage's folder."""

from __future__ import annotations

from typing import Any

from study.context import StageContext


def run(config: Any, ctx: StageContext) -> str:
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
