"""``study report PROTOCOL [PROTOCOL ...]``: rebuild one report, or compare several runs side by side."""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from study._files import atomic_dir
from study.errors import StudyError
from study.report.build import (
    copy_static,
    environment,
    package_versions,
    protocol_hashes,
)
from study.report.sections import read_csv, read_json
from study.report.tables import TableWriter


def build_reports(protocol_paths: Sequence[str | Path]) -> Path:
    """Build the report of one protocol's completed run, or a comparison page of several.

    Parameters
    ----------
    protocol_paths : sequence of path
        One protocol: its report is (re)built from its completed run, through
        the runner's report stage (``reports/<name>/index.html``). Two or more:
        a page comparing their models and expertise groups side by side,
        ``reports/compare-<name>-<name>.../index.html`` (in the first
        protocol's reports folder), beside links to each protocol's report.

    Returns
    -------
    Path
        The ``index.html`` written.

    Raises
    ------
    StudyError
        If a protocol is invalid, or a stage the page needs has not completed.
    """
    from study.protocol import load_protocol
    from study.runner import run_protocol

    if not protocol_paths:
        raise StudyError("study report: name at least one protocol")
    protocols = [load_protocol(path) for path in protocol_paths]
    names = [p.name for p in protocols]
    if len(set(names)) != len(names):
        raise StudyError(f"study report: protocol {next(n for n in names if names.count(n) > 1)} named twice")
    if len(protocols) == 1:
        protocol = protocols[0]
        run_protocol(protocol, only="report", force=["report"])
        return protocol.report_dir / "index.html"
    return build_comparison(protocols)


def _completed(protocol: Any, stage: str) -> Path:
    from study.runner import STAGES, read_manifest

    folder = next(s for s in STAGES if s.name == stage).output_dir(protocol)
    if read_manifest(folder) is None:
        raise StudyError(f"protocol {protocol.name}: stage {stage} has not completed; run "
                         f"`study run {protocol.source or protocol.name} --until {stage}` first")
    return folder


def build_comparison(protocols: Sequence[Any], built: _dt.datetime | None = None) -> Path:
    """The comparison page of several protocols' completed runs (see :func:`build_reports`).

    The folder is written next to its final place and renamed into it, so an
    error never leaves half a page.
    """
    from study.analysis import load_plan

    reports = protocols[0].paths.reports
    target = reports / ("compare-" + "-".join(p.name for p in protocols))
    with atomic_dir(target) as partial:
        copy_static(partial)
        tables = TableWriter(partial)
        models, groups, model_effect, runs = [], [], [], []
        for protocol in protocols:
            train = _completed(protocol, "train")
            analysis = _completed(protocol, "analysis")
            plan = load_plan(protocol.analysis.plan)
            summary = read_csv(train / "summary.csv")
            summary.insert(0, "protocol", protocol.name)
            models.append(summary)
            meta = read_json(analysis / "analysis.json")
            by = plan.dependent_variables.by
            cells = read_csv(analysis / "cells.csv", dtype={by: str})
            anova = read_csv(analysis / "anova.csv", dtype={by: str})
            groups.append(_by_factor(cells, anova, plan, "between", protocol.name))
            model_effect.append(_by_factor(cells, anova, plan, "within", protocol.name))
            report = protocol.report_dir / "index.html"
            runs.append({"name": protocol.name, "description": protocol.description, "seed": protocol.seed,
                         "respondents": meta["n_subjects"], "subjects": meta["subjects"],
                         "source": meta.get("source", "unknown"), "hash": protocol_hashes(protocol)["content"][:12],
                         "report": os.path.relpath(report, target) if report.is_file() else None})
        names = [p.name for p in protocols]
        model_table = _models_side_by_side(pd.concat(models, ignore_index=True), names)
        group_table = _side_by_side(groups, names)
        effect_table = _side_by_side(model_effect, names)
        page = environment().get_template("compare.html.j2").render(
            runs=runs, built=(built or _dt.datetime.now(_dt.UTC)).isoformat(timespec="seconds"),
            versions=package_versions(),
            models=tables.add("models", pd.concat(models, ignore_index=True),
                              "Test top-1 accuracy, mean (± sd) across folds, per experiment, model and window; "
                              "the oracle ceiling and the baselines included.", shown=model_table),
            groups=tables.add("expertise_groups", pd.concat(groups, ignore_index=True),
                              "Expertise groups: each group's mean score over both videos, and the Knowledge "
                              "p-value, per protocol.", shown=group_table),
            effects=tables.add("model_effect", pd.concat(model_effect, ignore_index=True),
                               "The two models: each video's mean score over both groups, and the Model p-value, "
                               "per protocol.", shown=effect_table),
        )
        (partial / "index.html").write_text(page, encoding="utf-8")
    return target / "index.html"


def _by_factor(cells: pd.DataFrame, anova: pd.DataFrame, plan: Any, effect: str, name: str) -> pd.DataFrame:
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
        rows.append({"protocol": name, by: item,
                     **{factor.levels[level]: float(means.loc[item, level]) for level in factor.levels},
                     "p": float(p.iloc[0]) if len(p) else float("nan")})
    return pd.DataFrame(rows)


def _side_by_side(parts: list[pd.DataFrame], names: list[str]) -> pd.DataFrame:
    by = parts[0].columns[1]
    merged = None
    for part, name in zip(parts, names):
        values = part.drop(columns="protocol").set_index(by)
        values.columns = [f"{name}: {c}" for c in values.columns]
        merged = values if merged is None else merged.join(values, how="outer")
    shown = merged.reset_index()
    for column in shown.columns[1:]:
        is_p = column.endswith(": p")
        shown[column] = [("" if pd.isna(v) else ("< 0.001" if is_p and v < 0.001 else f"{v:.3f}" if is_p else f"{v:.2f}"))
                         for v in shown[column]]
    return shown


def _models_side_by_side(summary: pd.DataFrame, names: list[str]) -> pd.DataFrame:
    test = summary[(summary["split"] == "test") & (summary["top_k"] == 1)].copy()
    test["accuracy"] = [f"{100 * m:.1f}% (±{100 * s:.1f})" if pd.notna(s) else f"{100 * m:.1f}%"
                        for m, s in zip(test["mean"], test["sd"])]
    order = {"network": 0, "oracle": 1, "baseline": 2}
    wide = test.pivot_table(index=["experiment", "kind", "model", "window"], columns="protocol", values="accuracy",
                            aggfunc="first").reindex(columns=names)
    wide = wide.reset_index()
    wide = wide.assign(_o=wide["kind"].map(order)).sort_values(["experiment", "_o", "window", "model"]).drop(columns="_o")
    wide.columns.name = None
    return wide.fillna("")
