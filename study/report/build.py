"""Building a protocol's report folder: index.html, its assets and every table as CSV."""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata
import platform
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jinja2

from study import __version__
from study.report.config import ReportConfig
from study.report.sections import (
    Section,
    analysis_section,
    manifest_rows,
    models_section,
    participants_section,
    robot_section,
    schedule_section,
    survey_section,
)
from study.report.tables import TableWriter, number

PACKAGES = ("numpy", "pandas", "scipy", "statsmodels", "pingouin", "torch", "mujoco", "matplotlib", "jinja2",
            "pydantic", "imageio-ffmpeg", "sqlalchemy")
"""Package versions the provenance table lists."""

TEMPLATES = Path(__file__).parent / "templates"


def environment() -> jinja2.Environment:
    """The jinja2 environment of the report templates (autoescaped HTML)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def package_versions() -> dict[str, str]:
    """Installed versions of the study package and of the libraries it builds on."""
    versions = {"study": __version__, "python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def protocol_hashes(protocol: Any) -> dict[str, str]:
    """The protocol file's SHA-256 and the hash of its validated content (files it names included).

    The content hash leaves out ``paths``: where runs and reports go is not
    part of the study, and hashing those folders would hash every output.
    """
    from study.runner import hash_config

    source = protocol.source
    file_hash = hashlib.sha256(Path(source).read_bytes()).hexdigest() if source and Path(source).is_file() else ""
    content = {name: getattr(protocol, name) for name in type(protocol).model_fields if name != "paths"}
    return {"file": file_hash, "content": hash_config(content)}


def copy_static(output: Path) -> None:
    """The stylesheet beside the page (no CDN: the folder opens from disk)."""
    (output / "assets").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(TEMPLATES / "report.css", output / "assets" / "report.css")


def build_report(protocol: Any, inputs: Mapping[str, Path], output: Path, config: ReportConfig,
                 built: _dt.datetime | None = None) -> list[Section]:
    """Write ``output/index.html`` with its assets and tables from a completed run's stage folders.

    Parameters
    ----------
    protocol : Protocol
        The protocol the run used.
    inputs : mapping of str to Path
        Each stage's completed output folder, by stage name.
    output : Path
        An existing, empty folder.
    config : ReportConfig
    built : datetime, optional
        The build time shown in the provenance (default: now, UTC).

    Returns
    -------
    list of Section
        The sections written, in page order.

    Raises
    ------
    DataError
        If a completed stage folder lacks a file the report needs.
    """
    from study.analysis import load_plan

    output = Path(output)
    assets = output / "assets"
    copy_static(output)
    tables = TableWriter(output)
    plan = load_plan(protocol.analysis.plan)
    sections = [
        schedule_section(inputs["schedule"], protocol, tables),
        participants_section(inputs["participants"], protocol, tables),
    ]
    manifests = manifest_rows(dict(inputs))
    summaries = dict(zip(manifests["stage"], manifests["summary"]))
    sections.append(models_section(inputs["train"], inputs["dataset"], protocol, tables, assets, sections[1].origin))
    sections.append(robot_section(inputs["robot"], protocol, assets, summaries.get("robot", "")))
    survey = survey_section(inputs["survey"], protocol, tables)
    sections.append(survey)
    sections.append(analysis_section(inputs["analysis"], protocol, plan, tables, assets, config.error_bars,
                                     survey.origin))

    built = built or _dt.datetime.now(_dt.UTC)
    hashes = protocol_hashes(protocol)
    provenance = {
        "protocol": str(protocol.source or protocol.name), "protocol_sha256": hashes["file"],
        "content_hash": hashes["content"], "seed": protocol.seed, "built": built.isoformat(timespec="seconds"),
        "versions": package_versions(), "plan": str(protocol.analysis.plan),
    }
    stage_table = tables.add("stages", manifests, "Each stage's run: when it ended, how long it took, the hash "
                             "of its protocol slice and of its outputs.",
                             formats={"seconds": number(1)})
    versions_table = tables.add(
        "versions", _frame([{"package": k, "version": v} for k, v in provenance["versions"].items()]),
        "Package versions.")
    summary = _protocol_summary(protocol)
    page = environment().get_template("index.html.j2").render(
        title=config.title or protocol.description or protocol.name, protocol=protocol, summary=summary,
        provenance=provenance, sections=sections, stage_table=stage_table, versions_table=versions_table,
        ss_type=plan.tests.mixed_anova.ss_type, protocol_yaml=protocol_text(protocol),
        plan_yaml=Path(protocol.analysis.plan).read_text(encoding="utf-8"),
    )
    (output / "index.html").write_text(page, encoding="utf-8")
    return sections


def _frame(rows: list[dict[str, Any]]):
    import pandas as pd

    return pd.DataFrame(rows)


def _protocol_summary(protocol: Any) -> list[tuple[str, str]]:
    """Key facts of the protocol, in words, for the page's first table (the full file follows it)."""
    rows: list[tuple[str, str]] = [("name", protocol.name), ("seed", str(protocol.seed))]
    for name, experiment in protocol.experiments.items():
        participants = experiment.participants
        source = "simulated" if getattr(participants, "source", "simulate") == "simulate" else "recorded"
        count = getattr(participants, "count", None)
        if source == "recorded":
            count = len(getattr(participants, "files", ()) or ())
        windows = ", ".join(str(w) for w in experiment.window_sizes)
        rows.append((f"{name} experiment", f"{count} {source} participants; window sizes {windows}"))
    models = protocol.models
    facts = [", ".join(getattr(models, "architectures", []))]
    for key, text in (("folds", "{}-fold cross-validation"), ("batch_size", "batch {}"),
                      ("learning_rate", "learning rate {}"), ("patience", "patience {}"),
                      ("early_stopping", "early stopping on {}")):
        if hasattr(models, key):
            facts.append(text.format(getattr(models, key)))
    rows.append(("models", "; ".join(f for f in facts if f)))
    robot = protocol.robot
    robot_facts = (("duration_s", "{:g} s"), ("fps", "{} fps"), ("width_px", "{} px wide"), ("height_px", "{} px high"))
    rows.append(("robot videos", ", ".join(text.format(getattr(robot, key)) for key, text in robot_facts
                                           if hasattr(robot, key))))
    survey = protocol.survey
    survey_text = (f"{survey.respondents.experts} experts and {survey.respondents.novices} novices; "
                   f"responses: {getattr(survey, 'source', 'simulate')}; questionnaire {Path(survey.questionnaire).name}")
    rows.append(("survey", survey_text))
    rows.append(("analysis plan", Path(protocol.analysis.plan).name))
    return rows


def protocol_text(protocol: Any) -> str:
    """The protocol file as written (shown in full in the page), or '' without a file."""
    source = protocol.source
    return Path(source).read_text(encoding="utf-8") if source and Path(source).is_file() else ""
