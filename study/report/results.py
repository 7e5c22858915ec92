"""The report's questionnaire results: Table 2, the ANOVA, point plots and the analyses beyond the paper.

Everything is read from the analysis stage's folder through
:mod:`study.analysis.files`; which tables exist follows the analysis plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.analysis.files import load_meta, load_table
from study.analysis.plan import AnalysisPlan
from study.analysis.tables import table2_html
from study.paper import table2
from study.report.plots import ERROR_BARS, point_plots
from study.report.sections import ORIGIN_TEXT, Section
from study.report.tables import Table, TableWriter, number, p_value, percent


@dataclass(frozen=True)
class _Results:
    """What every part of the section needs: the stage folder, the plan and where things are written."""

    folder: Path
    plan: AnalysisPlan
    meta: dict[str, Any]
    tables: TableWriter
    assets: Path
    error_bars: str

    @property
    def by(self) -> str:
        """The plan's dependent-variable column (``statement``)."""
        return self.plan.dependent_variables.by

    @property
    def ss_name(self) -> str:
        """The sums of squares the stage used, in words."""
        return "Type III" if self.meta["ss_type"] == 3 else "Type II (pingouin)"

    def load(self, name: str, by_as_text: bool = True) -> pd.DataFrame:
        """One of the stage's tables, the dependent-variable column as text where it has one."""
        return load_table(self.folder, name, text_columns=[self.by] if by_as_text else [])


def analysis_section(
    folder: Path, plan: AnalysisPlan, tables: TableWriter, assets: Path, error_bars: str, survey_origin: str
) -> Section:
    """Table 2, the ANOVA, point plots, and the analyses beyond the paper.

    Parameters
    ----------
    folder : Path
        The analysis stage's completed folder.
    plan : AnalysisPlan
        The plan the stage ran.
    tables : TableWriter
        Where the page's tables go.
    assets : Path
        The page's ``assets/`` folder (the plots go to ``assets/plots/``).
    error_bars : {"ci95", "se", "sd"}
        The point plots' error bars (``report.error_bars``).
    survey_origin : str
        Where the responses come from (the survey section's origin).

    Returns
    -------
    Section
    """
    results = _Results(folder, plan, load_meta(folder), tables, assets, error_bars)
    section = Section(
        "analysis",
        "Questionnaire results",
        survey_origin,
        f"Scores of the {ORIGIN_TEXT.get(survey_origin, survey_origin)} respondents.",
    )
    section.paragraphs.append(_design_sentence(results))
    t2 = results.load("table2")
    section.tables += _table2_tables(results, t2)
    anova = results.load("anova")
    section.tables.append(
        tables.add(
            "anova",
            anova,
            f"Mixed ANOVA per {results.by}: F, degrees of freedom, p and partial eta squared ({results.ss_name}).",
            shown=anova[[results.by, "source", "ss", "df1", "df2", "ms", "f", "p_unc", "np2"]],
            formats={"p_unc": p_value(plan.alpha), "np2": number(3), "f": number(3), "ss": number(3), "ms": number(3)},
            raw=frozenset({"p_unc"}),
            headers={"p_unc": "p", "np2": "partial η²", "f": "F"},
        )
    )
    section.figures.append(_statement_plot(results, t2))

    items = list(dict.fromkeys(t2[results.by]))
    for method in results.meta.get("corrections", []):
        section.beyond_paper.append(_correction(results, method, len(items)))
    if plan.tests.nonparametric is not None:
        section.beyond_paper.append(_nonparametric(results))
    if plan.tests.reliability is not None:
        figure, extras = _subscales(results)
        section.beyond_figures.append(figure)
        section.beyond_paper += extras
    if results.meta.get("power"):
        section.beyond_paper.append(_power(results, anova))
    return section


def _design_sentence(results: _Results) -> str:
    plan, meta = results.plan, results.meta
    within, between = plan.factors.within, plan.factors.between
    groups = ", ".join(f"{n} {between.levels.get(k, k).lower()}" for k, n in meta["subjects"].items())
    return (
        f"Two-way mixed ANOVA per {results.by} ({meta['n_subjects']} respondents: {groups}): {within.title} "
        f"within subjects, {between.title} between subjects; {results.ss_name} sums of squares"
        + (" (as SPSS, JASP and R's afex report them)" if meta["ss_type"] == 3 else "")
        + f". p-values below {plan.alpha:g} in bold."
    )


def _table2_tables(results: _Results, t2: pd.DataFrame) -> list[Table]:
    """The run's Table 2 and, for the paper's design, the paper's own beside it."""
    plan, tables = results.plan, results.tables
    shown = [
        tables.add(
            "table2",
            t2,
            f"Table 2 layout: mean (SD) per cell and the p-values ({results.ss_name}).",
            html_text=table2_html(t2, plan),
        )
    ]
    if _paper_design(plan, t2[results.by]):
        published = table2()
        shown.append(
            tables.add(
                "table2_paper",
                published,
                "The paper's own Table 2, for comparison (as published).",
                html_text=table2_html(published, plan),
            )
        )
    return shown


def _paper_design(plan: AnalysisPlan, items: pd.Series) -> bool:
    """Whether a plan analyses the paper's design: its ten statements, its two models and groups."""
    return (
        list(items) == [f"s{k}" for k in range(1, 11)]
        and set(plan.factors.within.levels) == {"screen", "vr"}
        and set(plan.factors.between.levels) == {"novice", "expert"}
    )


def _statement_plot(results: _Results, t2: pd.DataFrame) -> dict[str, str]:
    within, between = results.plan.factors.within, results.plan.factors.between
    by = results.by
    cells = results.load("cells")
    items = list(dict.fromkeys(t2[by]))
    titles = dict(zip(t2[by], t2["label"], strict=True))
    point_plots(
        cells,
        by,
        items,
        titles,
        within.levels,
        between.levels,
        results.assets / "plots" / "statements.svg",
        results.error_bars,
    )
    return {
        "src": "assets/plots/statements.svg",
        "caption": f"Mean score per {by} by {within.title.lower()} and {between.title.lower()}; "
        f"error bars: {ERROR_BARS[results.error_bars]}.",
    }


def _correction(results: _Results, method: str, n_items: int) -> Table:
    alpha = results.plan.alpha
    return results.tables.add(
        method,
        results.load(method),
        f"{method.capitalize()} correction across the {n_items} {results.by}s, each effect a family.",
        formats={"p_unc": p_value(alpha), "p_corr": p_value(alpha)},
        raw=frozenset({"p_unc", "p_corr"}),
        headers={"p_unc": "p", "p_corr": f"p ({method})", "m": "family size"},
    )


def _nonparametric(results: _Results) -> Table:
    within, between = results.plan.factors.within, results.plan.factors.between
    return results.tables.add(
        "nonparametric",
        results.load("nonparametric"),
        f"Rank-based checks per {results.by}: Wilcoxon signed-rank for {within.title.lower()}, "
        f"Mann-Whitney U for {between.title.lower()} (on each respondent's mean over the two videos); rbc: "
        "rank-biserial correlation.",
        formats={"p_unc": p_value(results.plan.alpha), "rbc": number(2), "cles": number(2)},
        raw=frozenset({"p_unc"}),
        headers={"p_unc": "p"},
    )


def _subscales(results: _Results) -> tuple[dict[str, str], list[Table]]:
    """Reliability, the subscale point plot, the subscale ANOVA and cells."""
    plan, tables = results.plan, results.tables
    within, between = plan.factors.within, plan.factors.between
    reliability = results.load("reliability", by_as_text=False)
    extras = [
        tables.add(
            "reliability",
            reliability,
            f"Cronbach's alpha of each subscale per {within.title.lower()}, with its "
            f"{plan.tests.reliability.ci:.0%} confidence interval.",
            formats={"alpha": number(2), "ci_low": number(2), "ci_high": number(2)},
        )
    ]
    sub_cells = results.load("subscale_cells", by_as_text=False)
    sub_anova = results.load("subscale_anova", by_as_text=False)
    subscales = list(plan.tests.reliability.subscales)
    point_plots(
        sub_cells,
        "subscale",
        subscales,
        {s: s.replace("_", " ") for s in subscales},
        within.levels,
        between.levels,
        results.assets / "plots" / "subscales.svg",
        results.error_bars,
        columns=4,
    )
    figure = {
        "src": "assets/plots/subscales.svg",
        "caption": f"Subscale scores (mean of their {results.by}s) by {within.title.lower()} "
        f"and {between.title.lower()}; error bars: {ERROR_BARS[results.error_bars]}.",
    }
    extras.append(
        tables.add(
            "subscale_anova",
            sub_anova,
            f"Mixed ANOVA of the subscale scores ({results.ss_name}).",
            shown=sub_anova[["subscale", "source", "df1", "df2", "f", "p_unc", "np2"]],
            formats={"p_unc": p_value(plan.alpha), "np2": number(3), "f": number(3)},
            raw=frozenset({"p_unc"}),
            headers={"p_unc": "p", "np2": "partial η²", "f": "F"},
        )
    )
    extras.append(
        tables.add(
            "subscale_cells",
            sub_cells,
            "Subscale scores: mean, SD and n per cell.",
            formats={"mean": number(2), "sd": number(2)},
        )
    )
    return figure, extras


def _power(results: _Results, anova: pd.DataFrame) -> Table:
    """Respondents needed for the target power, with the power at the observed sample size."""
    power, by = results.meta["power"], results.by
    summary = results.load("power_summary")
    curve = results.load("power")
    at_observed = f"power at n = {power['observed_n']}"
    shown = summary.assign(
        n_required=[
            ("> " + str(int(n_max))) if not np.isfinite(n) else str(int(n))
            for n, n_max in zip(summary["n_required"], summary["largest_n"], strict=True)
        ]
    )
    observed = curve[curve["n_total"] == power["observed_n"]][[by, "effect", "power"]].rename(
        columns={"power": at_observed}
    )
    shown = shown.merge(observed, on=[by, "effect"], how="left").merge(
        anova[[by, "effect", "np2"]].rename(columns={"np2": "observed partial η²"}), on=[by, "effect"], how="left"
    )
    return results.tables.add(
        "power",
        curve,
        f"Simulated power: respondents needed for {power['target']:.0%} power at the observed "
        f"effects ({power['simulations']} simulated studies per size; {power['simulator']}; sizes split between "
        "the groups as in the data). Power at observed effects is post hoc: it says what a replication "
        "would need if the effects observed here were the true ones.",
        shown=shown[[by, "source", "observed partial η²", "n_required", at_observed]],
        formats={at_observed: percent(0), "observed partial η²": number(3)},
        headers={"n_required": f"respondents for {power['target']:.0%} power"},
    )
