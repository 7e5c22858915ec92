"""The report's sections, each read from one stage's output folder through that stage's loaders.

Every section says where its data come from (``origin``: simulated,
recorded, generated from the protocol). A section whose stage did not run
for a part of the study (an experiment left out of the protocol) says so in
words; a file missing from a completed stage is an error, never an empty
section. The questionnaire results are in :mod:`study.report.results`.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

from study._manifest import read_manifest
from study.errors import DataError, missing_from_stage
from study.paper import model_results
from study.participants.config import ExperimentParticipants
from study.participants.files import load_participants, load_qc
from study.report.config import ReportConfig
from study.report.tables import Table, TableWriter, number, percent
from study.robot.files import ACCURACY, BLINDING, FILMS, read_accuracy, read_blinding, read_films
from study.schedule.files import load_events, load_meta
from study.stimuli.files import clip_path, load_clip_meta, load_speech
from study.survey.files import load_responses
from study.train.files import figure_files, load_metrics, load_summary

EXPERIMENT_TITLES = {
    "screen": "Screen experiment (2D animation, eye tracker)",
    "vr": "VR experiment (3D animation, headset)",
}
CONDITION_TITLES = {"screen": "screen-trained model (2D animation)", "vr": "VR-trained model (3D animation)"}
ORIGIN_TEXT = {
    "simulated": "simulated",
    "recorded": "recorded",
    "mixed": "simulated and recorded",
    "generated": "generated from the protocol",
    "unknown": "origin not recorded",
}

Loaded = TypeVar("Loaded")


@dataclass
class Section:
    """One section of the page."""

    id: str
    title: str
    origin: str
    origin_note: str = ""
    paragraphs: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[dict[str, str]] = field(default_factory=list)
    videos: list[dict[str, str]] = field(default_factory=list)
    beyond_paper: list[Table] = field(default_factory=list)
    beyond_figures: list[dict[str, str]] = field(default_factory=list)
    absent: list[str] = field(default_factory=list)
    figure7: list[dict[str, str]] = field(default_factory=list)
    figure7_notes: list[str] = field(default_factory=list)

    @property
    def origin_text(self) -> str:
        """Where the section's data come from, in words."""
        return ORIGIN_TEXT.get(self.origin, self.origin)


def read(load: Callable[..., Loaded], folder: Path, *args: Any) -> Loaded:
    """What a stage's loader reads from its completed folder; a missing or unreadable file is a DataError.

    The loaders of :mod:`study.<stage>.files` know the file names; this only
    turns their I/O errors into one line naming the file.
    """
    try:
        return load(folder, *args)
    except FileNotFoundError as error:
        missing = error.filename or folder
        raise missing_from_stage(missing) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DataError(
            f"{folder}: a file of this completed stage folder is not readable: {str(error).splitlines()[0]}"
        ) from None


def experiment_title(experiment: str) -> str:
    """The experiment's name in headings and captions."""
    return EXPERIMENT_TITLES.get(experiment, experiment)


def absent_experiments(config: ReportConfig) -> list[str]:
    """A sentence for each experiment the protocol leaves out."""
    present = set(config.experiments())
    return [
        f"The protocol has no {EXPERIMENT_TITLES[name].split(' (')[0].lower()}: nothing to show for it."
        for name in ("screen", "vr")
        if name not in present
    ]


# ---------------------------------------------------------------- schedule


def add_clips(section: Section, folder: Path | None, config: ReportConfig, tables: TableWriter) -> None:
    """The stimuli stage's clips beside their schedules: size, rate, projection, voices, where the file is."""
    if folder is None:
        return
    rows = []
    for experiment in config.experiments():
        meta = read(load_clip_meta, folder, experiment)
        speech = read(load_speech, folder, experiment)
        clip = clip_path(folder, experiment)
        rows.append(
            {
                "experiment": experiment,
                "clip": str(clip) if clip is not None else "not rendered (stimuli.render: false)",
                "size_px": f"{meta['width_px']} x {meta['height_px']}",
                "fps": float(meta["fps"]),
                "frames": int(meta["frames"]),
                "projection": meta["projection"],
                "utterances": 0 if speech is None else len(speech),
            }
        )
    section.tables.append(
        tables.add(
            "stimuli_clips",
            pd.DataFrame(rows),
            "The clips the participants watch, rendered from the schedules (frame k of a clip is frame k of its "
            "schedule); the areas of interest labelling uses are projected from the rendered figures.",
            formats={"fps": number(2)},
            headers={"size_px": "size (px)", "utterances": "spoken lines"},
        )
    )


def schedule_section(folder: Path, config: ReportConfig, tables: TableWriter) -> Section:
    """The stimulus schedules: length, situations and how often each activity occurs."""
    section = Section(
        "schedule",
        "Stimulus schedules",
        "generated",
        "Built from the protocol's schedule settings (the paper's sections 3.1.1 and 3.1.2).",
    )
    overview = []
    for experiment in config.experiments():
        meta = read(load_meta, folder, experiment)
        events = read(load_events, folder, experiment)
        activities, spoken = _activities(events)
        overview.append(
            {
                "experiment": experiment,
                "rate_hz": meta.rate_hz,
                "n_frames": meta.n_frames,
                "duration_s": meta.n_frames / meta.rate_hz,
                "situations": len(events),
                "targets": ", ".join(meta.target_names),
                "person_situations": len(activities),
                "with_speech": spoken,
            }
        )
        counts = activities.value_counts().rename_axis("activity").reset_index(name="person_situations")
        section.tables.append(
            tables.add(
                f"schedule_{experiment}_activities",
                counts,
                f"{experiment_title(experiment)}: how often each activity occurs (one count per person and situation).",
            )
        )
    section.tables.insert(
        0,
        tables.add(
            "schedule_overview",
            pd.DataFrame(overview),
            "Length and content of each stimulus.",
            formats={"rate_hz": number(2), "duration_s": number(1)},
            headers={
                "rate_hz": "rate (Hz)",
                "n_frames": "frames",
                "duration_s": "duration (s)",
                "person_situations": "person-situations",
                "with_speech": "with a speech line",
            },
        ),
    )
    section.absent = absent_experiments(config)
    return section


def _activities(events: pd.DataFrame) -> tuple[pd.Series, int]:
    """Every person-situation's activity (absent people left out), and how many carry a speech line."""
    activity_columns = [c for c in events.columns if c.endswith("_activity")]
    speech_columns = [c for c in events.columns if c.endswith("_speech")]
    activities = pd.Series(events[activity_columns].to_numpy().ravel()).astype(str)
    activities = activities[~activities.isin(["", "absent", "nan"])]
    spoken = int((events[speech_columns].astype(str) != "").to_numpy().sum()) if speech_columns else 0
    return activities, spoken


# ---------------------------------------------------------------- participants


def experiment_participants(config: ReportConfig) -> list[tuple[str, ExperimentParticipants]]:
    """Each configured experiment's participants section, screen first, typed (``items()`` types them object)."""
    return [(name, part) for name, part in config.participants.items() if isinstance(part, ExperimentParticipants)]


def participants_section(folder: Path, config: ReportConfig, tables: TableWriter) -> Section:
    """Who watched the stimuli, and the ingestion quality control per participant."""
    origins = set()
    section = Section("participants", "Participants and ingestion quality control", "unknown")
    for experiment, part in experiment_participants(config):
        people = read(load_participants, folder, experiment)
        qc = read(load_qc, folder, experiment)
        simulated = part.participants.source == "simulate"
        origins.add("simulated" if simulated else "recorded")
        described = _demographics(people)
        section.paragraphs.append(
            f"{experiment_title(experiment)}: {len(people)} {'simulated' if simulated else 'recorded'} participants"
            + (f" ({described})" if described else "")
            + "; "
            f"{qc['frames_kept'].sum() / max(qc['frames'].sum(), 1):.1%} of their frames kept."
        )
        section.tables.append(
            tables.add(
                f"qc_{experiment}",
                qc,
                f"{experiment_title(experiment)}: ingestion quality control, "
                "one row per participant (samples read and excluded, frames kept, kept frames per target).",
                formats={"kept_share": percent(1)},
            )
        )
    section.origin = origins.pop() if len(origins) == 1 else "mixed"
    section.origin_note = (
        "Device files written by the participant simulator and read through the same ingestion as real recordings."
        if section.origin == "simulated"
        else "Device recordings ingested by the study's readers."
    )
    section.absent = absent_experiments(config)
    return section


def _demographics(people: pd.DataFrame) -> str:
    """``9 men, 6 women, age 25.4 ± 3.14 years`` from the participants table's sex and age columns."""
    ages = pd.to_numeric(people["age_y"], errors="coerce") if "age_y" in people else pd.Series(dtype=float)
    sexes = people["sex"].astype(object).fillna("").astype(str).value_counts().to_dict() if "sex" in people else {}
    words = {"m": ("man", "men"), "f": ("woman", "women")}
    sex_text = ", ".join(
        f"{n} {words[s][n != 1]}" if s in words else f"sex not recorded for {n}"
        for s, n in sorted(sexes.items(), key=lambda kv: (kv[0] not in words, kv[0]))
    )
    age_text = f"age {ages.mean():.1f} ± {ages.std(ddof=1):.2f} years" if ages.notna().sum() > 1 else ""
    return ", ".join(t for t in (sex_text, age_text) if t)


# ---------------------------------------------------------------- models


def mean_sd(mean: float, sd: float) -> str:
    """An accuracy share as ``61.5% (±3.9)``; blank when there is none."""
    if mean is None or not np.isfinite(mean):
        return ""
    return f"{100 * mean:.1f}%" + (f" (±{100 * sd:.1f})" if sd is not None and np.isfinite(sd) else "")


def model_results_table(summary: pd.DataFrame, experiment: str) -> pd.DataFrame:
    """Accuracy mean (± sd) across folds per model and window, train and test, top-1 to top-3.

    Rows: the networks, the oracle ceiling, the baselines; with the share of
    the oracle ceiling each model's test top-1 reaches.
    """
    here = summary[summary["experiment"] == experiment].copy()
    order = {"network": 0, "oracle": 1, "baseline": 2}
    rows = []
    keys = here[["kind", "model", "window"]].drop_duplicates()
    keys = keys.assign(_order=keys["kind"].map(order).fillna(3)).sort_values(["_order", "window", "model"])
    for _, key in keys.iterrows():
        part = here[(here["kind"] == key["kind"]) & (here["model"] == key["model"]) & (here["window"] == key["window"])]
        row: dict[str, Any] = {"kind": key["kind"], "model": key["model"], "window": int(key["window"])}
        for split in ("train", "test"):
            for k in sorted(part["top_k"].unique()):
                cell = part[(part["split"] == split) & (part["top_k"] == k)]
                row[f"{split} top-{k}"] = mean_sd(cell["mean"].iloc[0], cell["sd"].iloc[0]) if len(cell) else ""
        oracle = here[
            (here["kind"] == "oracle")
            & (here["window"] == key["window"])
            & (here["split"] == "test")
            & (here["top_k"] == 1)
        ]["mean"]
        mine = part[(part["split"] == "test") & (part["top_k"] == 1)]["mean"]
        row["share of oracle (test top-1)"] = (
            f"{mine.iloc[0] / oracle.iloc[0]:.0%}" if len(oracle) and len(mine) and oracle.iloc[0] > 0 else ""
        )
        rows.append(row)
    return pd.DataFrame(rows)


def models_section(
    train: Path, config: ReportConfig, tables: TableWriter, assets: Path, participants_origin: str
) -> Section:
    """Cross-validated accuracy per architecture and window, baselines, oracle ceiling, Figures 5 and 6."""
    section = Section(
        "models",
        "Gaze models",
        participants_origin,
        f"Trained and evaluated on the {ORIGIN_TEXT.get(participants_origin, participants_origin)} participants' gaze.",
    )
    summary = read(load_summary, train)
    metrics = read(load_metrics, train)
    section.paragraphs.append(
        f"{int(summary['folds'].max())}-fold cross-validation grouped by social situation; early stopping: "
        f"{metrics.get('early_stopping_note', metrics.get('early_stopping', 'not recorded'))}. "
        "Accuracy is the share of samples whose looked-at target is among the model's top k "
        "(the paper's detection attempts); the oracle ceiling always answers each window's majority label, "
        "the best any model of these inputs can do."
    )
    paper = model_results()
    for experiment in config.experiments():
        if experiment not in set(summary["experiment"]):
            raise DataError(f"{train}: the train stage's summary has no results for experiment {experiment}")
        _experiment_models(
            section,
            tables,
            experiment,
            summary,
            metrics.get("experiments", {}).get(experiment, {}),
            paper[paper["experiment"] == experiment],
        )
    section.figures = _train_figures(train, assets)
    section.absent = absent_experiments(config)
    return section


def _experiment_models(
    section: Section,
    tables: TableWriter,
    experiment: str,
    summary: pd.DataFrame,
    info: dict[str, Any],
    reported: pd.DataFrame,
) -> None:
    """One experiment's accuracy table, chosen predictor, training windows and the paper's figures."""
    title = experiment_title(experiment)
    section.tables.append(
        tables.add(
            f"models_{experiment}",
            summary[summary["experiment"] == experiment],
            f"{title}: accuracy, mean (± sd) across folds.",
            shown=model_results_table(summary, experiment),
        )
    )
    chosen = info.get("predictor") or {}
    if chosen:
        section.paragraphs.append(
            f"{title}: the robot uses the {chosen.get('architecture')} with window {chosen.get('window')} "
            "(highest mean test top-1)."
        )
    datasets = info.get("datasets") or {}
    if datasets:
        frame = pd.DataFrame([{"window": int(w), **d} for w, d in datasets.items()])
        section.tables.append(
            tables.add(
                f"datasets_{experiment}",
                frame,
                f"{title}: training windows (unique windows with per-label counts).",
                headers={
                    "n_windows": "unique windows",
                    "n_samples": "samples",
                    "compression_ratio": "samples per unique window",
                },
            )
        )
    if len(reported):
        accuracy = [mean_sd(m, s) for m, s in zip(reported["mean"], reported["sd"], strict=True)]
        shown = reported.assign(accuracy=accuracy)[["model", "window", "split", "top_k", "accuracy"]]
        section.tables.append(
            tables.add(
                f"paper_models_{experiment}",
                reported,
                f"{title}: what the paper reports (sections 4 and 5), for comparison.",
                shown=shown.astype(object).fillna(""),
            )
        )


def _train_figures(train: Path, assets: Path) -> list[dict[str, str]]:
    """The train stage's figures, copied beside the page, with captions."""
    figures = []
    for svg in figure_files(train):
        target = assets / "figures" / svg.name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(svg, target)
        # The train stage names its figures <e>_accuracy.svg and <e>_comparison.svg (study.train.files).
        experiment = svg.stem.split("_")[0]
        what = (
            "accuracy against detection attempts per window and architecture, train and test (as the paper's "
            f"Figure {5 if experiment == 'screen' else 6})"
            if svg.stem.endswith("accuracy")
            else "networks against the baselines and the oracle ceiling"
        )
        figures.append({"src": f"assets/figures/{svg.name}", "caption": f"{experiment_title(experiment)}: {what}."})
    if not figures:
        raise DataError(f"{train}: no figures in a completed train stage folder")
    return figures


# ---------------------------------------------------------------- robot


def robot_section(folder: Path, config: ReportConfig, assets: Path, manifest_summary: str) -> Section:
    """The evaluation videos the respondents rated, playable in the page, in the survey's condition order."""
    section = (
        Section("robot", "The robot's evaluation videos", "simulated", VIDEO_ORIGINS["rendered"])
        if config.robot.films is None
        else Section("robot", "The robot's evaluation videos", "recorded", VIDEO_ORIGINS["filmed"])
    )
    conditions = config.survey.conditions
    videos = read_blinding(folder, conditions)
    if videos is None:
        raise DataError(f"{folder}: no {BLINDING} in a completed robot stage folder (rerun that stage with --force)")
    target = assets / "videos"
    target.mkdir(parents=True, exist_ok=True)
    for condition in conditions:
        video = videos[condition]
        shutil.copyfile(video.path, target / video.name)
        section.videos.append(
            {
                "src": f"assets/videos/{video.name}",
                "condition": condition,
                "title": CONDITION_TITLES.get(condition, condition),
                "name": video.name,
            }
        )
    section.paragraphs.append(
        "Respondents saw these as 'Video 1' and 'Video 2' without knowing which model drives which; "
        f"the report names the conditions (from {BLINDING})."
        + (f" Stage summary: {manifest_summary}" if manifest_summary else "")
    )
    return section


VIDEO_ORIGINS = {
    "rendered": "Rendered with MuJoCo: a simulated Nao whose head follows each condition's gaze model.",
    "filmed": "Filmed sessions of the robot (robot.films), one per condition, imported and blinded as rendered "
    "videos are.",
}


VIDEOS_SEEN = {
    "rendered": "the rendered videos of a simulated Nao (MuJoCo)",
    "filmed": "filmed sessions of the robot (robot.films), blinded as rendered videos are",
}
"""What the respondents saw, as the survey section says it."""


def add_films(section: Section, folder: Path, tables: TableWriter) -> None:
    """Where each filmed video came from and what was done to it; nothing for rendered videos."""
    films = read_films(folder)
    if films is None:
        return
    table = pd.DataFrame([asdict(film) for film in films]).fillna("none")
    table["reasons"] = table["reasons"].map("; ".join)
    section.tables.append(
        tables.add(
            "robot_films",
            table,
            f"The filmed sessions the respondents saw (from {FILMS}): each source file, its SHA-256, codec, sound "
            "and length, and what the survey serves.",
        )
    )


def add_perception(section: Section, folder: Path, tables: TableWriter) -> None:
    """The robot's perceived against true features per condition, when it perceived from simulated sensors.

    Nothing is added when the robot stage read the scenario's true features (``robot.perception.source:
    oracle``, which writes no accuracy table).
    """
    accuracies = read_accuracy(folder)
    if accuracies is None:
        return
    rows = [
        {
            "condition": a.condition,
            "feature": f.feature,
            "true_frames": f.true_frames,
            "perceived_frames": f.perceived_frames,
            "true_positive": f.true_positive,
            "precision": f.precision,
            "recall": f.recall,
            "f1": f.f1,
        }
        for a in accuracies
        for f in a.features
    ]
    formats = {name: number(3) for name in ("precision", "recall", "f1")}
    section.beyond_paper.append(
        tables.add(
            "robot_perception",
            pd.DataFrame(rows),
            "The simulated robot's perception (robot.perception.source: simulated): per condition and feature, "
            "person-frames perceived against the scenario's truth.",
            formats=formats,
        )
    )
    agreement = pd.DataFrame(
        [{"condition": a.condition, "steps": a.steps, "target_agreement": a.target_agreement} for a in accuracies]
    )
    section.beyond_paper.append(
        tables.add(
            "robot_target_agreement",
            agreement,
            "Target agreement: the share of predictor steps whose target person from the perceived features is the "
            f"one from the true features (from {ACCURACY}).",
            formats={"target_agreement": percent(1)},
        )
    )


# ---------------------------------------------------------------- survey

SURVEY_SOURCES = {
    "simulate": "Simulated respondents (the survey stage's respondent model, stored through the same path as "
    "web answers).",
    "web": "Answers collected with the survey web app.",
    "import": "Answers imported from an online form tool's export.",
}


def survey_section(folder: Path, config: ReportConfig, tables: TableWriter) -> Section:
    """Who answered the questionnaire, in which counterbalanced order."""
    source = config.survey.source
    section = Section(
        "survey",
        "Questionnaire respondents",
        "simulated" if source == "simulate" else "recorded",
        SURVEY_SOURCES[source],
    )
    responses = load_responses(folder)
    people = responses.drop_duplicates("respondent")
    columns = [c for c in ("knowledge", "sequence") if c in people.columns]
    if columns:
        counts = people.groupby(columns).size().rename("respondents").reset_index()
        section.tables.append(
            tables.add(
                "survey_respondents", counts, "Respondents per knowledge group and video order (counterbalanced)."
            )
        )
    section.paragraphs.append(f"{len(people)} respondents gave {len(responses)} ratings.")
    section.paragraphs.append(f"They rated {VIDEOS_SEEN['rendered' if config.robot.films is None else 'filmed']}.")
    return section


# ---------------------------------------------------------------- provenance


def manifest_rows(inputs: dict[str, Path]) -> pd.DataFrame:
    """One row per stage: when it ran, how long, its hashes and its summary line."""
    rows = []
    for stage, folder in inputs.items():
        manifest = read_manifest(folder) or {}
        rows.append(
            {
                "stage": stage,
                "ended": manifest.get("ended", ""),
                "seconds": manifest.get("seconds"),
                "config_hash": str(manifest.get("config_hash", ""))[:12],
                "output_hash": str(manifest.get("output_hash", ""))[:12],
                "files": len(manifest.get("outputs", {})),
                "summary": manifest.get("summary", ""),
            }
        )
    return pd.DataFrame(rows)
