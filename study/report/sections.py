"""The report's sections, each read from one stage's output folder.

Every section says where its data come from (``origin``: simulated,
recorded, generated from the protocol). A section whose stage did not run
for a part of the study (an experiment left out of the protocol) says so in
words; a file missing from a completed stage is an error, never an empty
section.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.errors import DataError
from study.report.tables import Table, TableWriter, number, p_value, percent

EXPERIMENT_TITLES = {"screen": "Screen experiment (2D animation, eye tracker)", "vr": "VR experiment (3D animation, headset)"}
CONDITION_TITLES = {"screen": "screen-trained model (2D animation)", "vr": "VR-trained model (3D animation)"}
ORIGIN_TEXT = {
    "simulated": "simulated",
    "recorded": "recorded",
    "mixed": "simulated and recorded",
    "generated": "generated from the protocol",
    "unknown": "origin not recorded",
}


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

    @property
    def origin_text(self) -> str:
        return ORIGIN_TEXT.get(self.origin, self.origin)


def read_csv(path: Path, **kwargs: Any) -> pd.DataFrame:
    """A stage's CSV output; a missing or unreadable file is a DataError naming it."""
    try:
        return pd.read_csv(path, **kwargs)
    except FileNotFoundError:
        raise DataError(f"{path}: missing from a completed stage folder (rerun that stage with --force)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: not a readable CSV: {str(error).splitlines()[0]}") from None


def read_json(path: Path) -> Any:
    """A stage's JSON output; a missing or malformed file is a DataError naming it."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: missing from a completed stage folder (rerun that stage with --force)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: not valid JSON: {error}") from None


def _experiments(protocol: Any) -> list[str]:
    return [name for name, _ in protocol.experiments.items()]


def _absent_experiments(protocol: Any) -> list[str]:
    present = set(_experiments(protocol))
    return [f"The protocol has no {EXPERIMENT_TITLES[name].split(' (')[0].lower()}: nothing to show for it."
            for name in ("screen", "vr") if name not in present]


# ---------------------------------------------------------------- schedule

def schedule_section(folder: Path, protocol: Any, tables: TableWriter) -> Section:
    """The stimulus schedules: length, situations and how often each activity occurs."""
    section = Section("schedule", "Stimulus schedules", "generated",
                      "Built from the protocol's schedule settings (the paper's sections 3.1.1 and 3.1.2).")
    overview = []
    for experiment in _experiments(protocol):
        meta = read_json(folder / experiment / "meta.json")
        events = read_csv(folder / experiment / "events.csv", keep_default_na=False)
        activity_columns = [c for c in events.columns if c.endswith("_activity")]
        speech_columns = [c for c in events.columns if c.endswith("_speech")]
        activities = pd.Series(events[activity_columns].to_numpy().ravel()).astype(str)
        activities = activities[~activities.isin(["", "absent", "nan"])]
        spoken = int((events[speech_columns].astype(str) != "").to_numpy().sum()) if speech_columns else 0
        n_frames = int(meta["n_frames"])
        rate = float(meta["rate_hz"])
        overview.append({
            "experiment": experiment, "rate_hz": rate, "n_frames": n_frames, "duration_s": n_frames / rate,
            "situations": len(events), "targets": ", ".join(meta.get("target_names", [])),
            "person_situations": len(activities), "with_speech": spoken,
        })
        counts = activities.value_counts().rename_axis("activity").reset_index(name="person_situations")
        section.tables.append(tables.add(
            f"schedule_{experiment}_activities", counts,
            f"{EXPERIMENT_TITLES.get(experiment, experiment)}: how often each activity occurs "
            "(one count per person and situation).",
        ))
    section.tables.insert(0, tables.add(
        "schedule_overview", pd.DataFrame(overview), "Length and content of each stimulus.",
        formats={"rate_hz": number(2), "duration_s": number(1)},
        headers={"rate_hz": "rate (Hz)", "n_frames": "frames", "duration_s": "duration (s)",
                 "person_situations": "person-situations", "with_speech": "with a speech line"},
    ))
    section.absent = _absent_experiments(protocol)
    return section


# ---------------------------------------------------------------- participants

def participants_section(folder: Path, protocol: Any, tables: TableWriter) -> Section:
    """Who watched the stimuli, and the ingestion quality control per participant."""
    origins = set()
    section = Section("participants", "Participants and ingestion quality control", "unknown")
    for experiment, config in protocol.experiments.items():
        people = read_csv(folder / experiment / "participants.csv", dtype={"id": str})
        qc = read_csv(folder / experiment / "qc.csv", dtype={"participant": str})
        source = config.participants.source
        origins.add("simulated" if source == "simulate" else "recorded")
        ages = pd.to_numeric(people.get("age_y"), errors="coerce") if "age_y" in people else pd.Series(dtype=float)
        sexes = people["sex"].astype(object).fillna("").astype(str).value_counts().to_dict() if "sex" in people else {}
        words = {"m": ("man", "men"), "f": ("woman", "women")}
        sex_text = ", ".join(f"{n} {words[s][n != 1]}" if s in words else f"sex not recorded for {n}"
                             for s, n in sorted(sexes.items(), key=lambda kv: (kv[0] not in words, kv[0]), reverse=False))
        age_text = f"age {ages.mean():.1f} ± {ages.std(ddof=1):.2f} years" if ages.notna().sum() > 1 else ""
        section.paragraphs.append(
            f"{EXPERIMENT_TITLES.get(experiment, experiment)}: {len(people)} "
            f"{'simulated' if source == 'simulate' else 'recorded'} participants"
            + (f" ({', '.join(t for t in (sex_text, age_text) if t)})" if sex_text or age_text else "") + "; "
            f"{qc['frames_kept'].sum() / max(qc['frames'].sum(), 1):.1%} of their frames kept."
        )
        shown = qc.copy()
        formats = {"kept_share": percent(1)}
        section.tables.append(tables.add(
            f"qc_{experiment}", qc, f"{EXPERIMENT_TITLES.get(experiment, experiment)}: ingestion quality control, "
            "one row per participant (samples read and excluded, frames kept, kept frames per target).",
            shown=shown, formats=formats,
        ))
    section.origin = origins.pop() if len(origins) == 1 else "mixed"
    section.origin_note = ("Device files written by the participant simulator and read through the same "
                           "ingestion as real recordings." if section.origin == "simulated" else
                           "Device recordings ingested by the study's readers.")
    section.absent = _absent_experiments(protocol)
    return section


# ---------------------------------------------------------------- models

def _mean_sd(mean: float, sd: float) -> str:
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
                row[f"{split} top-{k}"] = _mean_sd(cell["mean"].iloc[0], cell["sd"].iloc[0]) if len(cell) else ""
        oracle = here[(here["kind"] == "oracle") & (here["window"] == key["window"]) & (here["split"] == "test")
                      & (here["top_k"] == 1)]["mean"]
        mine = part[(part["split"] == "test") & (part["top_k"] == 1)]["mean"]
        row["share of oracle (test top-1)"] = (
            f"{mine.iloc[0] / oracle.iloc[0]:.0%}" if len(oracle) and len(mine) and oracle.iloc[0] > 0 else "")
        rows.append(row)
    return pd.DataFrame(rows)


def models_section(train: Path, dataset: Path, protocol: Any, tables: TableWriter, assets: Path,
                   participants_origin: str) -> Section:
    """Cross-validated accuracy per architecture and window, baselines, oracle ceiling, Figures 5 and 6."""
    from study.report.paper import paper_model_results

    section = Section("models", "Gaze models", participants_origin,
                      f"Trained and evaluated on the {ORIGIN_TEXT.get(participants_origin, participants_origin)} "
                      "participants' gaze.")
    summary = read_csv(train / "summary.csv")
    metrics = read_json(train / "metrics.json")
    section.paragraphs.append(
        f"{int(summary['folds'].max())}-fold cross-validation grouped by social situation; early stopping: "
        f"{metrics.get('early_stopping_note', metrics.get('early_stopping', 'not recorded'))}. "
        "Accuracy is the share of samples whose looked-at target is among the model's top k "
        "(the paper's detection attempts); the oracle ceiling always answers each window's majority label, "
        "the best any model of these inputs can do."
    )
    paper = paper_model_results()
    for experiment in _experiments(protocol):
        if experiment not in set(summary["experiment"]):
            raise DataError(f"{train / 'summary.csv'}: no results for experiment {experiment}")
        title = EXPERIMENT_TITLES.get(experiment, experiment)
        table = model_results_table(summary, experiment)
        section.tables.append(tables.add(
            f"models_{experiment}", summary[summary["experiment"] == experiment], f"{title}: accuracy, mean (± sd) "
            "across folds.", shown=table,
        ))
        info = metrics.get("experiments", {}).get(experiment, {})
        chosen = info.get("predictor") or {}
        if chosen:
            section.paragraphs.append(
                f"{title}: the robot uses the {chosen.get('architecture')} with window {chosen.get('window')} "
                "(highest mean test top-1)."
            )
        datasets = info.get("datasets") or {}
        if datasets:
            frame = pd.DataFrame([{"window": int(w), **d} for w, d in datasets.items()])
            section.tables.append(tables.add(
                f"datasets_{experiment}", frame, f"{title}: training windows (unique windows with per-label counts).",
                headers={"n_windows": "unique windows", "n_samples": "samples", "compression_ratio": "samples per unique window"},
            ))
        reported = paper[paper["experiment"] == experiment]
        if len(reported):
            shown = reported.assign(accuracy=[_mean_sd(m, s) for m, s in zip(reported["mean"], reported["sd"])])
            shown = shown[["model", "window", "split", "top_k", "accuracy"]].astype(object).fillna("")
            section.tables.append(tables.add(
                f"paper_models_{experiment}", reported, f"{title}: what the paper reports (sections 4 and 5), for "
                "comparison.", shown=shown,
            ))
    for svg in sorted((train / "figures").glob("*.svg")):
        target = assets / "figures" / svg.name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(svg, target)
        experiment = svg.stem.split("_")[0]
        what = ("accuracy against detection attempts per window and architecture, train and test (as the paper's "
                f"Figure {5 if experiment == 'screen' else 6})" if svg.stem.endswith("accuracy")
                else "networks against the baselines and the oracle ceiling")
        section.figures.append({"src": f"assets/figures/{svg.name}",
                                "caption": f"{EXPERIMENT_TITLES.get(experiment, experiment)}: {what}."})
    if not section.figures:
        raise DataError(f"{train / 'figures'}: no figures in a completed train stage folder")
    section.absent = _absent_experiments(protocol)
    return section


# ---------------------------------------------------------------- robot

def robot_section(folder: Path, protocol: Any, assets: Path, manifest_summary: str) -> Section:
    """The two evaluation videos, playable in the page."""
    section = Section("robot", "The robot's evaluation videos", "simulated",
                      "Rendered with MuJoCo: a simulated Nao whose head follows each condition's gaze model.")
    blinding = read_json(folder / "blinding.json")
    if not isinstance(blinding, dict) or not blinding:
        raise DataError(f"{folder / 'blinding.json'}: expected a mapping of video file to condition")
    target = assets / "videos"
    target.mkdir(parents=True, exist_ok=True)
    for name, condition in sorted(blinding.items(), key=lambda kv: kv[1]):
        source = folder / "videos" / name
        if not source.is_file():
            raise DataError(f"{source}: named in blinding.json but missing")
        shutil.copyfile(source, target / name)
        section.videos.append({"src": f"assets/videos/{name}", "condition": condition,
                               "title": CONDITION_TITLES.get(condition, condition), "name": name})
    section.paragraphs.append(
        "Respondents saw these as 'Video 1' and 'Video 2' without knowing which model drives which; "
        "the report names the conditions (from blinding.json)."
        + (f" Stage summary: {manifest_summary}" if manifest_summary else "")
    )
    return section


# ---------------------------------------------------------------- survey

def survey_section(folder: Path, protocol: Any, tables: TableWriter) -> Section:
    """Who answered the questionnaire, in which counterbalanced order."""
    source = protocol.survey.source
    origin = "simulated" if source == "simulate" else "recorded"
    section = Section("survey", "Questionnaire respondents", origin,
                      {"simulate": "Simulated respondents (the survey stage's respondent model, "
                                   "stored through the same path as web answers).",
                       "web": "Answers collected with the survey web app.",
                       "import": "Answers imported from an online form tool's export."}[source])
    responses = read_csv(folder / "responses.csv", dtype=str, keep_default_na=False)
    people = responses.drop_duplicates("respondent")
    columns = [c for c in ("knowledge", "sequence") if c in people.columns]
    if columns:
        counts = people.groupby(columns).size().rename("respondents").reset_index()
        section.tables.append(tables.add(
            "survey_respondents", counts, "Respondents per knowledge group and video order (counterbalanced)."))
    section.paragraphs.append(f"{len(people)} respondents gave {len(responses)} ratings.")
    return section


# ---------------------------------------------------------------- analysis

def analysis_section(folder: Path, protocol: Any, plan: Any, tables: TableWriter, assets: Path,
                     error_bars: str, survey_origin: str) -> Section:
    """Table 2, the ANOVA, point plots, and the analyses beyond the paper."""
    from study.analysis import table2_html
    from study.report.paper import paper_table2
    from study.report.plots import ERROR_BARS, point_plots

    meta = read_json(folder / "analysis.json")
    ss_name = "Type III" if meta["ss_type"] == 3 else "Type II (pingouin)"
    section = Section("analysis", "Questionnaire results", survey_origin,
                      f"Scores of the {ORIGIN_TEXT.get(survey_origin, survey_origin)} respondents.")
    by = plan.dependent_variables.by
    within, between = plan.factors.within, plan.factors.between
    t2 = read_csv(folder / "table2.csv", dtype={by: str})
    section.paragraphs.append(
        f"Two-way mixed ANOVA per {by} ({meta['n_subjects']} respondents: "
        + ", ".join(f"{n} {between.levels.get(k, k).lower()}" for k, n in meta["subjects"].items())
        + f"): {within.title} within subjects, {between.title} between subjects; {ss_name} sums of squares"
        + (" (as SPSS, JASP and R's afex report them)" if meta["ss_type"] == 3 else "")
        + f". p-values below {plan.alpha:g} in bold."
    )
    section.tables.append(tables.add(
        "table2", t2, f"Table 2 layout: mean (SD) per cell and the p-values ({ss_name}).",
        html_text=table2_html(t2, plan)))
    if _paper_design(plan, t2[by]):
        published = paper_table2()
        section.tables.append(tables.add(
            "table2_paper", published, "The paper's own Table 2, for comparison (as published).",
            html_text=table2_html(published, plan)))
    anova = read_csv(folder / "anova.csv", dtype={by: str})
    section.tables.append(tables.add(
        "anova", anova, f"Mixed ANOVA per {by}: F, degrees of freedom, p and partial eta squared ({ss_name}).",
        shown=anova[[by, "source", "ss", "df1", "df2", "ms", "f", "p_unc", "np2"]],
        formats={"p_unc": p_value(plan.alpha), "np2": number(3), "f": number(3), "ss": number(3), "ms": number(3)},
        raw=frozenset({"p_unc"}), headers={"p_unc": "p", "np2": "partial η²", "f": "F"}))

    cells = read_csv(folder / "cells.csv", dtype={by: str})
    items = list(dict.fromkeys(t2[by]))
    titles = dict(zip(t2[by], t2["label"]))
    point_plots(cells, by, items, titles, within.levels, between.levels, assets / "plots" / "statements.svg",
                error_bars)
    section.figures.append({"src": "assets/plots/statements.svg",
                            "caption": f"Mean score per {by} by {within.title.lower()} and {between.title.lower()}; "
                                       f"error bars: {ERROR_BARS[error_bars]}."})

    extras = section.beyond_paper
    for method in meta.get("corrections", []):
        corrected = read_csv(folder / f"{method}.csv", dtype={by: str})
        extras.append(tables.add(
            method, corrected, f"{method.capitalize()} correction across the {len(items)} {by}s, each effect a family.",
            formats={"p_unc": p_value(plan.alpha), "p_corr": p_value(plan.alpha)}, raw=frozenset({"p_unc", "p_corr"}),
            headers={"p_unc": "p", "p_corr": f"p ({method})", "m": "family size"}))
    if plan.tests.nonparametric is not None:
        ranks = read_csv(folder / "nonparametric.csv", dtype={by: str})
        extras.append(tables.add(
            "nonparametric", ranks, f"Rank-based checks per {by}: Wilcoxon signed-rank for {within.title.lower()}, "
            f"Mann-Whitney U for {between.title.lower()} (on each respondent's mean over the two videos); rbc: "
            "rank-biserial correlation.",
            formats={"p_unc": p_value(plan.alpha), "rbc": number(2), "cles": number(2)}, raw=frozenset({"p_unc"}),
            headers={"p_unc": "p"}))
    if plan.tests.reliability is not None:
        reliability = read_csv(folder / "reliability.csv")
        extras.append(tables.add(
            "reliability", reliability, f"Cronbach's alpha of each subscale per {within.title.lower()}, with its "
            f"{plan.tests.reliability.ci:.0%} confidence interval.",
            formats={"alpha": number(2), "ci_low": number(2), "ci_high": number(2)}))
        sub_cells = read_csv(folder / "subscale_cells.csv")
        sub_anova = read_csv(folder / "subscale_anova.csv")
        subscales = list(plan.tests.reliability.subscales)
        point_plots(sub_cells, "subscale", subscales, {s: s.replace("_", " ") for s in subscales},
                    within.levels, between.levels, assets / "plots" / "subscales.svg", error_bars, columns=4)
        section.beyond_figures.append({"src": "assets/plots/subscales.svg",
                                       "caption": f"Subscale scores (mean of their {by}s) by {within.title.lower()} "
                                                  f"and {between.title.lower()}; error bars: {ERROR_BARS[error_bars]}."})
        extras.append(tables.add(
            "subscale_anova", sub_anova, f"Mixed ANOVA of the subscale scores ({ss_name}).",
            shown=sub_anova[["subscale", "source", "df1", "df2", "f", "p_unc", "np2"]],
            formats={"p_unc": p_value(plan.alpha), "np2": number(3), "f": number(3)}, raw=frozenset({"p_unc"}),
            headers={"p_unc": "p", "np2": "partial η²", "f": "F"}))
        extras.append(tables.add("subscale_cells", sub_cells, "Subscale scores: mean, SD and n per cell.",
                                 formats={"mean": number(2), "sd": number(2)}))
    power = meta.get("power")
    if power:
        summary = read_csv(folder / "power_summary.csv", dtype={by: str})
        curve = read_csv(folder / "power.csv", dtype={by: str})
        shown = summary.assign(n_required=[("> " + str(int(n_max))) if not np.isfinite(n) else str(int(n))
                                           for n, n_max in zip(summary["n_required"], summary["largest_n"])])
        observed = curve[curve["n_total"] == power["observed_n"]][[by, "effect", "power"]].rename(
            columns={"power": f"power at n = {power['observed_n']}"})
        shown = shown.merge(observed, on=[by, "effect"], how="left").merge(
            anova[[by, "effect", "np2"]].rename(columns={"np2": "observed partial η²"}), on=[by, "effect"], how="left")
        extras.append(tables.add(
            "power", curve, f"Simulated power: respondents needed for {power['target']:.0%} power at the observed "
            f"effects ({power['simulations']} simulated studies per size; {power['simulator']}; sizes split between "
            "the groups as in the data). Power at observed effects is post hoc: it says what a replication "
            "would need if the effects observed here were the true ones.",
            shown=shown[[by, "source", "observed partial η²", "n_required", f"power at n = {power['observed_n']}"]],
            formats={f"power at n = {power['observed_n']}": percent(0), "observed partial η²": number(3)},
            headers={"n_required": f"respondents for {power['target']:.0%} power"}))
    return section


def _paper_design(plan: Any, items: Any) -> bool:
    """Whether a plan analyses the paper's design: its ten statements, its two models and groups."""
    return (list(items) == [f"s{k}" for k in range(1, 11)]
            and set(plan.factors.within.levels) == {"screen", "vr"}
            and set(plan.factors.between.levels) == {"novice", "expert"})


def manifest_rows(inputs: dict[str, Path]) -> pd.DataFrame:
    """One row per stage: when it ran, how long, its hashes and its summary line."""
    from study.runner import read_manifest

    rows = []
    for stage, folder in inputs.items():
        manifest = read_manifest(folder) or {}
        rows.append({
            "stage": stage, "ended": manifest.get("ended", ""), "seconds": manifest.get("seconds"),
            "config_hash": str(manifest.get("config_hash", ""))[:12],
            "output_hash": str(manifest.get("output_hash", ""))[:12],
            "files": len(manifest.get("outputs", {})), "summary": manifest.get("summary", ""),
        })
    return pd.DataFrame(rows)
