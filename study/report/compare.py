"""The comparison page of several studies' completed runs: their models and expertise groups side by side.

:func:`write_comparison` gets each run's report slice and the folders of its
train and analysis stages (``study report A.yaml B.yaml``,
:mod:`study.commands.report`, finds them) and reads them through the stages'
loaders.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from study.analysis.files import load_meta, load_table
from study.analysis.plan import AnalysisPlan, load_plan
from study.report.build import copy_static, environment, package_versions, protocol_hashes
from study.report.config import ReportConfig
from study.report.files import INDEX
from study.report.sections import read
from study.report.tables import TableWriter
from study.train.files import load_summary

__all__ = ["ComparedRun", "write_comparison"]


@dataclass(frozen=True)
class ComparedRun:
    """One run on the comparison page.

    Attributes
    ----------
    config : ReportConfig
        The run's report slice (the study's facts, its analysis plan).
    train, analysis : Path
        Its completed train and analysis stage folders.
    report : str or None
        The link to its own report, relative to the comparison page; None when it is not built.
    """

    config: ReportConfig
    train: Path
    analysis: Path
    report: str | None = None

    @property
    def name(self) -> str:
        """The study's name."""
        return self.config.study.name


def write_comparison(folder: Path, runs: Sequence[ComparedRun], built: _dt.datetime | None = None) -> Path:
    """Write the comparison page of ``runs`` into ``folder`` (an existing, empty folder); return its index.html.

    Raises
    ------
    DataError
        If a run's train or analysis folder lacks a file the page needs.
    """
    copy_static(folder)
    tables = TableWriter(folder)
    names = [run.name for run in runs]
    models, groups, model_effect, facts = [], [], [], []
    for run in runs:
        plan = load_plan(run.config.analysis.plan)
        summary = read(load_summary, run.train)
        summary.insert(0, "protocol", run.name)
        models.append(summary)
        by = plan.dependent_variables.by
        cells = load_table(run.analysis, "cells", text_columns=[by])
        anova = load_table(run.analysis, "anova", text_columns=[by])
        groups.append(_by_factor(cells, anova, plan, "between", run.name))
        model_effect.append(_by_factor(cells, anova, plan, "within", run.name))
        facts.append(_run_facts(run))
    all_models, all_groups, all_effects = (
        pd.concat(parts, ignore_index=True) for parts in (models, groups, model_effect)
    )
    page = (
        environment()
        .get_template("compare.html.j2")
        .render(
            runs=facts,
            built=(built or _dt.datetime.now(_dt.UTC)).isoformat(timespec="seconds"),
            versions=package_versions(),
            models=tables.add(
                "models",
                all_models,
                "Test top-1 accuracy, mean (± sd) across folds, per experiment, model and window; "
                "the oracle ceiling and the baselines included.",
                shown=_models_side_by_side(all_models, names),
            ),
            groups=tables.add(
                "expertise_groups",
                all_groups,
                "Expertise groups: each group's mean score over both videos, and the Knowledge p-value, per protocol.",
                shown=_side_by_side(groups, names),
            ),
            effects=tables.add(
                "model_effect",
                all_effects,
                "The two models: each video's mean score over both groups, and the Model p-value, per protocol.",
                shown=_side_by_side(model_effect, names),
            ),
        )
    )
    (folder / INDEX).write_text(page, encoding="utf-8")
    return folder / INDEX


def _run_facts(run: ComparedRun) -> dict[str, Any]:
    """The run's box on the page: who it is, how many respondents, where they come from, its report."""
    meta = load_meta(run.analysis)
    study = run.config.study
    return {
        "name": study.name,
        "description": study.description,
        "seed": study.seed,
        "respondents": meta.n_subjects,
        "subjects": meta.subjects,
        "source": meta.source,
        "hash": protocol_hashes(run.config)["content"][:12],
        "report": run.report,
    }


def _by_factor(cells: pd.DataFrame, anova: pd.DataFrame, plan: AnalysisPlan, effect: str, name: str) -> pd.DataFrame:
    """Per dependent variable: the mean of each level of one factor (over the other) and its p-value."""
    by = plan.dependent_variables.by
    factor = plan.factors.between if effect == "between" else plan.factors.within
    column = "between" if effect == "between" else "within"
    weighted = cells.assign(total=cells["mean"] * cells["n"])
    means = weighted.groupby([by, column], sort=False)[["total", "n"]].sum()
    means = (means["total"] / means["n"]).unstack(column)
    rows = []
    for item in dict.fromkeys(cells[by]):
        p = anova[(anova[by] == item) & (anova["effect"] == effect)]["p_unc"]
        rows.append(
            {
                "protocol": name,
                by: item,
                **{factor.levels[level]: float(means.loc[item, level]) for level in factor.levels},
                "p": float(p.iloc[0]) if len(p) else float("nan"),
            }
        )
    return pd.DataFrame(rows)


def _side_by_side(parts: list[pd.DataFrame], names: list[str]) -> pd.DataFrame:
    """One row per dependent variable, each protocol's columns beside the others', formatted for the page."""
    by = parts[0].columns[1]
    frames = []
    for part, name in zip(parts, names, strict=True):
        values = part.drop(columns="protocol").set_index(by)
        values.columns = [f"{name}: {c}" for c in values.columns]
        frames.append(values)
    merged = frames[0]
    for values in frames[1:]:
        merged = merged.join(values, how="outer")
    shown = merged.reset_index()
    for column in shown.columns[1:]:
        shown[column] = [_cell(v, p_value=column.endswith(": p")) for v in shown[column]]
    return shown


def _cell(value: float, p_value: bool) -> str:
    if pd.isna(value):
        return ""
    if p_value:
        return "< 0.001" if value < 0.001 else f"{value:.3f}"
    return f"{value:.2f}"


def _models_side_by_side(summary: pd.DataFrame, names: list[str]) -> pd.DataFrame:
    """Test top-1 accuracy per experiment, kind, model and window, one column per protocol."""
    test = summary[(summary["split"] == "test") & (summary["top_k"] == 1)].copy()
    test["accuracy"] = [
        f"{100 * m:.1f}% (±{100 * s:.1f})" if pd.notna(s) else f"{100 * m:.1f}%"
        for m, s in zip(test["mean"], test["sd"], strict=True)
    ]
    order = {"network": 0, "oracle": 1, "baseline": 2}
    wide = test.pivot_table(
        index=["experiment", "kind", "model", "window"], columns="protocol", values="accuracy", aggfunc="first"
    ).reindex(columns=names)
    wide = wide.reset_index()
    wide = wide.assign(_o=wide["kind"].map(order)).sort_values(["experiment", "_o", "window", "model"])
    wide = wide.drop(columns="_o")
    wide.columns.name = None
    return wide.fillna("")
