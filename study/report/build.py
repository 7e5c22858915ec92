"""Building a study's report folder: index.html, its assets and every table as CSV.

Everything the page shows comes from the report stage's typed slice
(:class:`~study.report.config.ReportConfig`: the study's facts and every
earlier stage's settings) and from the stages' folders, read through their
loaders (``study/<stage>/files.py``).
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import platform
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd

from study import __version__
from study._manifest import hash_config, hash_file, read_manifest
from study.analysis.plan import AnalysisPlan, load_plan
from study.participants.config import ExperimentParticipants
from study.report.config import ReportConfig
from study.report.eyetracking import add_eyetracking
from study.report.figure7 import add_figure7
from study.report.files import INDEX
from study.report.gaze import add_gaze_validation
from study.report.planning import apriori_section, deviations_section, gaze_power_section
from study.report.respondents import add_respondent_flow
from study.report.results import analysis_section
from study.report.sections import (
    Section,
    add_clips,
    add_films,
    add_perception,
    experiment_participants,
    manifest_rows,
    models_section,
    participants_section,
    robot_section,
    schedule_section,
    survey_section,
)
from study.report.tables import Table, TableWriter, number
from study.robot.config import RobotConfig
from study.survey.config import SurveyConfig
from study.train.config import TrainConfig

PACKAGES = (
    "numpy",
    "pandas",
    "scipy",
    "statsmodels",
    "pingouin",
    "torch",
    "mujoco",
    "matplotlib",
    "jinja2",
    "pydantic",
    "imageio-ffmpeg",
    "sqlalchemy",
)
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


def protocol_hashes(config: ReportConfig) -> dict[str, str]:
    """The protocol file's SHA-256 and the hash of the study's validated settings.

    ``file`` is the hash of the protocol file as written (``config.study.source``).
    ``content`` hashes the report stage's slice as the runner hashes a slice
    (every stage's settings, the study's facts, and the content of every file
    they name: the questionnaire, the analysis plan), but not the protocol
    file's text: two protocols that differ only in comments, layout or where
    runs and reports go have the same content hash.
    """
    source = config.study.source
    file_hash = hash_file(source) if source is not None and source.is_file() else ""
    settings = config.model_copy(update={"study": config.study.model_copy(update={"source": None})})
    return {"file": file_hash, "content": hash_config(settings)}


def protocol_text(config: ReportConfig) -> str:
    """The protocol file as written (shown in full in the page), or '' without a file."""
    source = config.study.source
    return source.read_text(encoding="utf-8") if source is not None and source.is_file() else ""


def copy_static(output: Path) -> None:
    """The stylesheet beside the page (no CDN: the folder opens from disk)."""
    (output / "assets").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(TEMPLATES / "report.css", output / "assets" / "report.css")


def build_report(
    config: ReportConfig, inputs: Mapping[str, Path], output: Path, built: _dt.datetime | None = None
) -> list[Section]:
    """Write ``output/index.html`` with its assets and tables from a completed run's stage folders.

    Parameters
    ----------
    config : ReportConfig
        The report stage's slice: its options, the study's facts and every earlier stage's settings.
    inputs : mapping of str to Path
        Each stage's completed output folder, by stage name.
    output : Path
        An existing, empty folder.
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
    output = Path(output)
    copy_static(output)
    tables = TableWriter(output)
    plan = load_plan(config.analysis.plan)
    sections = _sections(config, plan, inputs, tables, output / "assets")
    stage_table, versions_table, provenance = _provenance(config, inputs, tables, built)
    page = (
        environment()
        .get_template("index.html.j2")
        .render(
            title=config.options.title or config.study.description or config.study.name,
            study=config.study,
            summary=protocol_summary(config),
            provenance=provenance,
            sections=sections,
            stage_table=stage_table,
            versions_table=versions_table,
            ss_type=plan.tests.mixed_anova.ss_type,
            protocol_yaml=protocol_text(config),
            plan_yaml=Path(config.analysis.plan).read_text(encoding="utf-8"),
        )
    )
    (output / INDEX).write_text(page, encoding="utf-8")
    return sections


def _sections(
    config: ReportConfig, plan: AnalysisPlan, inputs: Mapping[str, Path], tables: TableWriter, assets: Path
) -> list[Section]:
    """Every stage's section, in page order (each reads its stage's folder)."""
    manifests = manifest_rows(dict(inputs))
    summaries = dict(zip(manifests["stage"], manifests["summary"], strict=True))
    sections = [schedule_section(inputs["schedule"], config, tables)]
    add_clips(sections[0], inputs.get("stimuli"), config, tables)
    participants = participants_section(inputs["participants"], config, tables)
    sections.append(participants)
    add_eyetracking(participants, inputs["participants"], config, tables, assets)
    add_gaze_validation(participants, inputs, config, tables)
    models = models_section(inputs["train"], config, tables, assets, participants.origin)
    add_figure7(models, inputs, config, assets)
    sections.append(models)
    robot = robot_section(inputs["robot"], config, assets, summaries.get("robot", ""))
    add_films(robot, inputs["robot"], tables)
    add_perception(robot, inputs["robot"], tables)
    sections.append(robot)
    survey = survey_section(inputs["survey"], config, tables)
    add_respondent_flow(survey, inputs["survey"], inputs["analysis"], tables)
    sections.append(survey)
    sections.append(
        analysis_section(inputs["analysis"], plan, tables, assets, config.options.error_bars, survey.origin)
    )
    apriori = apriori_section(config, plan, tables, assets)
    if apriori is not None:
        sections.append(apriori)
    gaze = gaze_power_section(config, tables, assets)
    if gaze is not None:
        sections.append(gaze)
    deviated = deviations_section(config, plan, inputs["analysis"], tables)
    if deviated is not None:
        sections.append(deviated)
    return sections


def _provenance(
    config: ReportConfig, inputs: Mapping[str, Path], tables: TableWriter, built: _dt.datetime | None
) -> tuple[Table, Table, dict[str, Any]]:
    """The stages table, the versions table and the facts of the provenance section."""
    hashes = protocol_hashes(config)
    versions = package_versions()
    provenance: dict[str, Any] = {
        "protocol": str(config.study.source or config.study.name),
        "protocol_sha256": hashes["file"],
        "content_hash": hashes["content"],
        "seed": config.study.seed,
        "built": (built or _dt.datetime.now(_dt.UTC)).isoformat(timespec="seconds"),
        "versions": versions,
        "plan": str(config.analysis.plan),
    }
    manifests = {stage: read_manifest(folder) or {} for stage, folder in inputs.items()}
    machines = {stage: manifest.get("provenance") or {} for stage, manifest in manifests.items()}
    stages = manifest_rows(dict(inputs))
    stages.insert(3, "cpu_s", [machines[stage].get("stage_cpu_s") for stage in stages["stage"]])
    stages.insert(4, "host", [machines[stage].get("hostname", "") for stage in stages["stage"]])
    stages.insert(5, "engine", [_engine_text(machines[stage].get("engine")) for stage in stages["stage"]])
    jobs = (machines.get("train") or {}).get("jobs")
    note = ""
    if jobs:
        each = pd.DataFrame(jobs["each"])
        tables.add("train_jobs", each, "Each job of the train stage: wall and CPU seconds, worker, kept or run.")
        note = (
            f"The train stage's {jobs['total']} jobs ({jobs['ran']} run, {jobs['kept']} kept from an earlier run): "
            f"{jobs['wall_s']:.0f} s wall and {jobs['cpu_s']:.0f} s CPU in the jobs that ran; each job in "
            "tables/train_jobs.csv."
        )
    stage_table = tables.add(
        "stages",
        stages,
        "Each stage's run: when it ended, how long it took (wall and CPU seconds), where, the hash of its protocol "
        "slice and of its outputs.",
        formats={"seconds": number(1), "cpu_s": number(1)},
        note=note,
    )
    facts = _machine_rows(machines.get("train") or next((m for m in machines.values() if m), {}))
    versions = pd.DataFrame(facts + [{"package": k, "version": v} for k, v in versions.items()])
    versions_table = tables.add(
        "versions",
        versions,
        "The machine the train stage ran on (platform, processor, cores, git) and package versions.",
    )
    return stage_table, versions_table, provenance


def _engine_text(engine: Mapping[str, Any] | None) -> str:
    """A stage's engine in a few words (empty for stages without jobs)."""
    if not engine:
        return ""
    return f"{engine.get('kind')}, {engine.get('workers')} workers"


def _machine_rows(machine: Mapping[str, Any]) -> list[dict[str, str]]:
    """The versions table's first rows: where a manifest's stage ran, and the protocol's git commit."""
    if not machine:
        return []
    git = machine.get("git")
    commit = "not in a git repository" if not git else git["commit"] + (" (with changes)" if git.get("dirty") else "")
    return [
        {"package": "platform", "version": str(machine.get("platform", ""))},
        {"package": "processor", "version": str(machine.get("processor", ""))},
        {"package": "CPU cores", "version": str(machine.get("cpu_count", ""))},
        {"package": "git commit", "version": commit},
    ]


# ---------------------------------------------------------------- the protocol in words


def protocol_summary(config: ReportConfig) -> list[tuple[str, str]]:
    """Key facts of the study, in words, for the page's first table (the full protocol file follows it)."""
    participants = dict(experiment_participants(config))
    # PerExperiment.items() types its sections as object: the isinstance check gives the window sizes theirs
    windows = {n: sizes for n, sizes in config.dataset.items() if isinstance(sizes, list)}
    rows: list[tuple[str, str]] = [("name", config.study.name), ("seed", str(config.study.seed))]
    for name in config.experiments():
        rows.append(
            (
                f"{name} experiment",
                f"{_participant_facts(participants[name])}; window sizes {', '.join(str(w) for w in windows[name])}",
            )
        )
    rows.append(("models", _model_facts(config.train)))
    rows.append(("robot videos", _robot_facts(config.robot)))
    rows.append(("survey", _survey_facts(config.survey)))
    rows.append(("analysis plan", Path(config.analysis.plan).name))
    return rows


def _participant_facts(part: ExperimentParticipants) -> str:
    section = part.participants
    if section.source == "simulate":
        return f"{section.count} simulated participants"
    if section.files:
        return f"{len(section.files)} recorded participants"
    return f"recorded participants from {section.folder}"


def _model_facts(train: TrainConfig) -> str:
    return "; ".join(
        (
            ", ".join(train.architectures),
            f"{train.folds}-fold cross-validation",
            f"batch {train.batch_size}",
            f"learning rate {train.learning_rate}",
            f"patience {train.patience}",
            f"early stopping on {train.early_stopping}",
        )
    )


def _robot_facts(robot: RobotConfig) -> str:
    return f"{robot.duration_s:g} s, {robot.fps} fps, {robot.width_px} px wide, {robot.height_px} px high"


def _survey_facts(survey: SurveyConfig) -> str:
    return (
        f"{survey.respondents.experts} experts and {survey.respondents.novices} novices; "
        f"responses: {survey.source}; questionnaire {Path(survey.questionnaire).name}"
    )
