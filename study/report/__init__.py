"""The HTML study report: every stage's results in one self-contained folder.

Stage function :func:`run` writes ``reports/<protocol name>/index.html`` with
``assets/`` (stylesheet, figures, plots, the robot videos) and ``tables/``
(every table of the page as CSV) beside it; the folder opens from disk, with
no network. ``study report A.yaml [B.yaml ...]`` (:func:`build_reports`)
rebuilds one protocol's report from its completed run, or builds a
comparison page of several protocols' runs.
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use (study/_lazy.py).
_EXPORTS = {
    "ReportConfig": "study.report.config",
    "ReportOptions": "study.report.config",
    "StudyFacts": "study.report.config",
    "Table": "study.report.tables",
    "build_report": "study.report.build",
    "error_half_widths": "study.report.plots",
    "html_table": "study.report.tables",
    "package_versions": "study.report.build",
    "point_plots": "study.report.plots",
    "protocol_hashes": "study.report.build",
    "run": "study.report.stage",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
