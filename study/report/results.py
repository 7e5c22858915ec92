"""The report's questionnaire results: Table 2, the ANOVA, point plots and the analyses beyond the paper.

Everything is read from the analysis stage's folder through
:mod:`study.analysis.files`; which tables exist follows the analysis plan.
"""

from __future__ import annotations

import html
import itertools
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from study.analysis.apa import APA_COLUMNS
from study.analysis.files import APA_TXT, QQ_SVG, R_SCRIPT, SAV_LONG, SAV_WIDE, load_meta, load_table, table_file
from study.analysis.meta import AnalysisMeta, PowerSettings
from study.analysis.plan import AnalysisPlan, ReliabilityTest
from study.analysis.sphericity import CORRECTIONS, MAUCHLY_COLUMNS, SPHERICITY_COLUMNS
from study.analysis.tables import table2_html
from study.paper import table2
from study.report.plots import ERROR_BARS, point_plots
from study.report.sections import ORIGIN_TEXT, Section
from study.report.tables import Formatter, Table, TableWriter, as_float, html_table, number, p_value, percent

_NONE: Mapping[str, Any] = MappingProxyType({})
"""An empty mapping, the default of :meth:`_Results.add`'s keyword arguments."""


@dataclass(frozen=True)
class _Results:
    """What every part of the section needs: the stage folder, the plan and where things are written."""

    folder: Path
    plan: AnalysisPlan
    meta: AnalysisMeta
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
        return "Type III" if self.meta.ss_type == 3 else "Type II (pingouin)"

    def load(self, name: str, by_as_text: bool = True) -> pd.DataFrame:
        """One of the stage's tables, the dependent-variable column as text where it has one."""
        return load_table(self.folder, name, text_columns=[self.by] if by_as_text else [])

    def add(
        self,
        name: str,
        frame: pd.DataFrame,
        caption: str,
        columns: Sequence[str] | None = None,
        *,
        rows: pd.DataFrame | None = None,
        p: Mapping[str, str] = _NONE,
        digits: Mapping[str, int] = _NONE,
        formats: Mapping[str, Formatter] = _NONE,
        headers: Mapping[str, str] = _NONE,
        note: str = "",
    ) -> Table:
        """:meth:`TableWriter.add` with the section's habits: p-values in bold below alpha, fixed decimals.

        Parameters
        ----------
        name, frame, caption, note
            As :meth:`TableWriter.add`.
        columns : sequence of str, optional
            The columns the page shows (default: all).
        rows : DataFrame, optional
            What the page shows of ``frame`` where that is not all of it (some rows, or more columns).
        p : mapping of str to str
            The p-value columns and their headers.
        digits : mapping of str to int
            Columns shown with a fixed number of decimals.
        formats : mapping of str to formatter
            Other columns' formatters.
        headers : mapping of str to str
            Other columns' headers.
        """
        p_format = p_value(self.plan.alpha)
        shown = frame if rows is None else rows
        return self.tables.add(
            name,
            frame,
            caption,
            shown=shown[list(columns)] if columns is not None else shown,
            formats={column: p_format for column in p} | {c: number(d) for c, d in digits.items()} | dict(formats),
            raw=frozenset(p),
            headers={**p, **headers},
            note=note,
        )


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
    diagnostics = results.load("diagnostics") if _has(results, "diagnostics") else None
    section.tables.append(
        results.add(
            "anova",
            anova,
            f"Mixed ANOVA per {results.by}: F, degrees of freedom, p and partial eta squared ({results.ss_name}).",
            [results.by, "source", "ss", "df1", "df2", "ms", "f", "p_unc", "np2"],
            p={"p_unc": "p"},
            digits={"np2": 3, "f": 3, "ss": 3, "ms": 3},
            headers={"np2": "partial η²", "f": "F"},
            note=_anova_note(results, diagnostics),
        )
    )
    if diagnostics is not None and not diagnostics.empty:
        section.tables.append(
            results.add(
                "diagnostics",
                diagnostics,
                f"What could not be estimated, per {results.by}, analysis and effect, and why "
                "(the empty, NaN and infinite values of this section's tables).",
            )
        )
    section.figures.append(_statement_plot(results, t2))

    items = list(dict.fromkeys(t2[results.by]))
    for method in results.meta.corrections:
        section.beyond_paper.append(_correction(results, method, len(items)))
    if plan.tests.nonparametric is not None:
        section.beyond_paper.append(_nonparametric(results))
    if plan.tests.reliability is not None:
        figure, extras = _subscales(results, plan.tests.reliability)
        section.beyond_figures.append(figure)
        section.beyond_paper += extras
    if results.meta.power is not None:
        section.beyond_paper.append(_power(results, results.meta.power, anova))
    figures, extras = _beyond_anova(results, t2)
    section.beyond_figures += figures
    section.beyond_paper += extras
    return section


def _anova_note(results: _Results, diagnostics: pd.DataFrame | None) -> str:
    """The ANOVA table's note naming the dependent variables that the diagnostics table explains ("" if none)."""
    if diagnostics is None:
        return ""
    items = list(dict.fromkeys(diagnostics.loc[diagnostics["analysis"] == "anova", results.by]))
    if not items:
        return ""
    return f"{results.by.capitalize()} {', '.join(items)}: see the diagnostics table below for what their rows mean."


def _has(results: _Results, name: str) -> bool:
    return table_file(name) in results.meta.tables


def _beyond_anova(results: _Results, t2: pd.DataFrame) -> tuple[list[dict[str, str]], list[Table]]:
    """The tables and figures of the analyses beyond the paper's ANOVA that the plan ran."""
    tables: list[Table] = []
    figures: list[dict[str, str]] = []
    for name, part in _BEYOND:
        if _has(results, name):
            tables += part(results)
    if _has(results, "assumptions"):
        tables.append(_assumptions(results))
        figure = _qq_figure(results)
        if figure is not None:
            figures.append(figure)
    if _has(results, "apa"):
        tables.append(_apa(results))
    exports = _exports(results)
    if exports is not None:
        tables.append(exports)
    return figures, tables


def _effect_sizes(results: _Results) -> list[Table]:
    sizes = results.load("effect_sizes")
    ci = f"{float(sizes['ci'].iloc[0]):.0%}"
    return [
        results.add(
            "effect_sizes",
            sizes,
            f"Effect sizes per {results.by}: partial η² with its {ci} confidence interval (noncentral F inverted, as "
            "R's effectsize and MBESS) and generalized η² (afex's ges, comparable between the within and the "
            "between effect and across designs).",
            [results.by, "source", "f", "np2", "np2_low", "np2_high", "ges"],
            digits={"np2": 3, "np2_low": 3, "np2_high": 3, "ges": 3, "f": 2},
            headers={
                "f": "F",
                "np2": "partial η²",
                "np2_low": f"{ci} CI low",
                "np2_high": f"{ci} CI high",
                "ges": "generalized η²",
            },
        )
    ]


def _sphericity(results: _Results) -> list[Table]:
    within = results.plan.factors.within
    sph = results.load("sphericity")
    correction = results.meta.beyond.sphericity_correction or "GG"
    # the analysis's columns, each correction's epsilon beside its p
    corrected = list(itertools.chain(*CORRECTIONS.values()))
    shown = [results.by, *(c for c in SPHERICITY_COLUMNS if c not in ("effect", *corrected)), *corrected]
    mauchly_w, mauchly_p = MAUCHLY_COLUMNS
    p_headers = {"p_unc": "p", mauchly_p: "Mauchly p"} | {p: f"p ({name})" for name, (_, p) in CORRECTIONS.items()}
    return [
        results.add(
            "sphericity",
            sph,
            f"Sphericity of the {within.title.lower()} effects ({len(within.levels)} levels): Mauchly's test, "
            "Greenhouse-Geisser and Huynh-Feldt epsilons and the corrected p (afex's; Table 2 and the APA text "
            f"use {correction}).",
            shown,
            p=p_headers,
            digits={"f": 3, mauchly_w: 3} | {epsilon: 3 for epsilon, _ in CORRECTIONS.values()},
            headers={mauchly_w: "Mauchly W", "f": "F"} | {e: f"{name} ε" for name, (e, _) in CORRECTIONS.items()},
        )
    ]


def _pairwise(results: _Results) -> list[Table]:
    within, between = results.plan.factors.within, results.plan.factors.between
    pairs = results.load("pairwise")
    adjust = str(pairs["adjust"].iloc[0]) if len(pairs) else "holm"
    return [
        results.add(
            "pairwise",
            pairs,
            f"Pairwise comparisons of the {within.title.lower()} levels averaged over the "
            f"{between.title.lower()} groups, {adjust.capitalize()}-adjusted per {results.by} (as emmeans' pairs "
            "on afex's model).",
            [results.by, "contrast", "estimate", "se", "df", "t", "p_unc", "p_adj"],
            p={"p_unc": "p", "p_adj": f"p ({adjust})"},
            digits={"estimate": 3, "se": 3, "t": 3},
            headers={"se": "SE"},
        )
    ]


def _art(results: _Results) -> list[Table]:
    art = results.load("art")
    return [
        results.add(
            "art",
            art,
            f"Aligned rank transform ANOVA per {results.by} (Wobbrock et al., CHI 2011; ARTool's method): the "
            f"ranks aligned for each effect, in the mixed ANOVA ({results.ss_name}). Robust to the ratings being "
            "ordinal.",
            [results.by, "source", "df1", "df2", "f", "p_unc", "aligned_sum", "other_f_max"],
            p={"p_unc": "p"},
            digits={"f": 3, "other_f_max": 3},
            formats={"aligned_sum": _sci},
            headers={"f": "F", "aligned_sum": "Σ aligned", "other_f_max": "max F, other effects"},
            note="ARTool's checks: the aligned responses sum to 0 (Σ aligned), and an ANOVA of them gives the "
            "effects not aligned for F ≈ 0 (exactly 0 with equal groups; unequal groups leave a little).",
        )
    ]


def _bayes(results: _Results) -> list[Table]:
    within, between = results.plan.factors.within, results.plan.factors.between
    bayes = results.load("bayes")
    r = float(bayes["r"].iloc[0]) if len(bayes) else 0.707
    pairs_note = (
        f" With {len(within.levels)} {within.title.lower()} levels there is no one t test of the "
        f"{within.title.lower()} effect or the interaction: each pair of levels gets its own (the pair's "
        "difference scores, and those compared between the groups), uncorrected."
        if len(within.levels) > 2
        else ""
    )
    return [
        results.add(
            "bayes",
            bayes,
            f"Bayes factors BF10 (JZS, Cauchy prior r = {r:.3f}; R's BayesFactor::ttestBF), each effect as a t "
            f"test: {within.title} on the respondents' difference scores, {between.title} on their mean scores, "
            "the interaction on the difference scores between the groups. BF10 > 3: evidence for an effect; "
            "< 1/3: evidence for none." + pairs_note,
            [results.by, "source", "contrast", "t", "n1", "n2", "bf10"],
            digits={"t": 3, "bf10": 3},
            headers={"bf10": "BF10"},
        )
    ]


def _assumptions(results: _Results) -> Table:
    within, between = results.plan.factors.within, results.plan.factors.between
    checks = results.load("assumptions")
    return results.add(
        "assumptions",
        checks,
        f"Assumption checks per {results.by}, reported and not used to choose a test: Shapiro-Wilk on the ANOVA's "
        f"residuals (normality) and Levene's test across the {between.title.lower()} groups under each "
        f"{within.title.lower()} level (homogeneity).",
        [results.by, "test", "within", "statistic", "df1", "df2", "p_unc"],
        p={"p_unc": "p"},
        digits={"statistic": 3},
    )


def _qq_figure(results: _Results) -> dict[str, str] | None:
    """The analysis's Q-Q plots, copied into the page's assets; None where it drew none."""
    qq = results.folder / QQ_SVG
    if not qq.is_file():
        return None
    target = results.assets / "plots" / QQ_SVG
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(qq, target)
    return {
        "src": f"assets/plots/{QQ_SVG}",
        "caption": f"Normal Q-Q plots of the ANOVA's residuals per {results.by} (score minus its cell mean); "
        "the line through the quartiles. Five-point ratings make the steps.",
    }


def _sci(value: object) -> str:
    """A number that should be 0 up to rounding, in scientific notation (``1.8e-15``)."""
    try:
        return f"{as_float(value):.1e}"
    except (TypeError, ValueError):
        return "n/a"


def _clmm(results: _Results) -> list[Table]:
    """The cumulative link mixed models: their LR p beside the ANOVA's, the coefficients, proportional odds."""
    plan, by = results.plan, results.by
    within, between = plan.factors.within, plan.factors.between
    beside = results.load("clmm_anova")
    coefficients = results.load("clmm_coefficients")
    nominal = results.load("clmm_nominal")
    lr = results.load("clmm_lr_tests")
    crossed = lr[lr[by] == "all"]
    crossed_text = (
        "; across all statements (random intercepts per respondent and per statement, Laplace): "
        + ", ".join(f"{row['effect']} p = {float(row['p']):.3f}" for _, row in crossed.iterrows())
        if len(crossed)
        else ""
    )
    agree = beside.dropna(subset=["clmm_p"])
    short = sorted(set(beside.loc[beside["clmm_chisq"] < 0, by]), key=list(beside[by]).index)
    warning = (
        f" A negative χ² ({', '.join(short)}) means the larger model's fit stopped short of its maximum (its "
        f"log-likelihood below the smaller model's; see {table_file('clmm_fits')}): that p is not to be trusted."
        if short
        else ""
    )
    same = int(((agree["anova_p"] < plan.alpha) == (agree["clmm_p"] < plan.alpha)).sum())
    # statements whose models have no finite maximum, a singular Hessian or a huge SD, beside their numbers
    diagnostics = results.load("diagnostics") if _has(results, "diagnostics") else None
    flagged = [] if diagnostics is None else list(dict.fromkeys(diagnostics.loc[diagnostics["analysis"] == "clmm", by]))
    flagged_text = (
        f" {by.capitalize()} {', '.join(map(str, flagged))}: see the diagnostics table for which of their CLMM "
        "numbers cannot be read as estimates (no finite maximum, separation, a singular Hessian, a huge SD)."
        if flagged
        else ""
    )
    tables = [
        results.add(
            "clmm_anova",
            beside,
            f"The ratings as ordinal: a cumulative link mixed model per {by} (logit link, {within.title} x "
            f"{between.title}, a random intercept per respondent, 10-node adaptive quadrature; R's ordinal::clmm), "
            "its likelihood-ratio p beside the ANOVA's" + crossed_text + ".",
            [by, "source", "anova_f", "anova_p", "clmm_chisq", "clmm_df", "clmm_p"],
            p={"anova_p": "ANOVA p", "clmm_p": "CLMM p"},
            digits={"anova_f": 3, "clmm_chisq": 3},
            headers={"anova_f": "ANOVA F", "clmm_chisq": "CLMM LR χ²", "clmm_df": "df"},
            note=f"The two agree on p < {plan.alpha:g} for {same} of {len(agree)} effects. The likelihood-ratio "
            "tests compare nested models: the interaction against the main-effects model, each main effect by "
            "dropping it from the main-effects model." + warning + flagged_text,
        ),
        results.add(
            "clmm_coefficients",
            coefficients,
            f"The cumulative link mixed models' thresholds and coefficients (logit scale; treatment coding, the "
            f"plan's first levels as references; 'all': the model across all {by}s).",
            [by, "term", "kind", "estimate", "se", "z", "p"],
            p={"p": "p"},
            digits={"estimate": 3, "se": 3, "z": 3},
            headers={"se": "SE"},
            note=flagged_text.strip(),
        ),
    ]
    if len(nominal):
        tables.append(
            results.add(
                "clmm_nominal",
                nominal,
                f"Proportional odds, per {by}: each term's nominal-effects model (thresholds varying with the "
                "term) against the proportional-odds one, as ordinal::nominal_test; p < alpha says the term's "
                "effect differs between the thresholds.",
                [by, "term", "df", "lrt", "p", "boundary"],
                rows=nominal[nominal["term"] != "<none>"],
                p={"p": "p"},
                digits={"lrt": 3},
                headers={"lrt": "LR", "boundary": "at a boundary"},
            )
        )
    return tables


def _crossover(results: _Results) -> list[Table]:
    """The AB/BA crossover's effects, with what a significant sequence effect would mean for Table 2."""
    plan, by = results.plan, results.by
    within = plan.factors.within
    crossover = results.load("crossover")
    sequence = crossover[crossover["effect"] == "sequence"]
    significant = sequence.loc[sequence["p_unc"] < plan.alpha, by].tolist()
    found = (
        f"Here the sequence effect has p < {plan.alpha:g} for {len(significant)} of {len(sequence)} {by}s"
        + (f" ({', '.join(significant)})" if significant else "")
        + "."
    )
    table = results.add(
        "crossover",
        crossover,
        f"The AB/BA crossover per {by} (Jones & Kenward's analysis of the 2 x 2 crossover): the sequence "
        "(carryover) effect from the respondents' totals over the two videos, the period and the treatment "
        f"({within.title}) effects from their period differences, each a two-sample t test between the sequences.",
        [by, "effect", "contrast", "estimate", "se", "df", "t", "p_unc"],
        p={"p_unc": "p"},
        digits={"estimate": 3, "se": 3, "t": 3},
        headers={"se": "SE"},
        note="A significant sequence effect would mean that the order of the two videos changed the ratings (a "
        "carryover from the first video to the second, or respondents of the two orders differing): Table 2's "
        f"{within.title} effect would then mix the {within.title.lower()} with the order, and only the first "
        "video's ratings (a between-respondents comparison) would estimate it without that bias. The test "
        "compares respondents, not videos, so it has little power: a non-significant sequence effect is weak "
        "evidence of no carryover. " + found,
    )
    return [table]


_BEYOND: tuple[tuple[str, Callable[[_Results], list[Table]]], ...] = (
    ("effect_sizes", _effect_sizes),
    ("sphericity", _sphericity),
    ("pairwise", _pairwise),
    ("art", _art),
    ("crossover", _crossover),
    ("clmm_anova", _clmm),
    ("bayes", _bayes),
)
"""The analyses beyond the ANOVA whose one table (or tables) the section shows where the stage wrote it, in order."""


def _apa(results: _Results) -> Table:
    """The APA table with a sentence per dependent variable under it."""
    # Every APA cell is text as written (".12", "< .001"); read as numbers they would lose that.
    apa = load_table(results.folder, "apa", text_columns=[results.by, *APA_COLUMNS])
    ci = results.meta.beyond.effect_sizes_ci or 0.9
    shown = apa[["label", "source", "df", "f", "p", "np2", "np2_ci", "ges"]].rename(
        columns={
            "label": results.plan.dependent_variables.label,
            "source": "Effect",
            "f": "F",
            "np2": "partial η²",
            "np2_ci": f"{ci:.0%} CI",
            "ges": "generalized η²",
        }
    )
    body = html_table(shown.astype(str), headers={})
    sentences = "".join(
        f"<li>{html.escape(part['label'].iloc[0])}: "
        + "; ".join(f"{html.escape(str(row['source']))}, {html.escape(str(row['text']))}" for _, row in part.iterrows())
        + ".</li>"
        for _, part in apa.groupby(results.by, sort=False)
    )
    return results.tables.add(
        "apa",
        apa,
        f"The ANOVA in APA style (also {APA_TXT} and {table_file('apa')} in the analysis folder): F, degrees of "
        "freedom, p, "
        f"partial η² with its {ci:.0%} CI and generalized η², and a sentence per {results.by}.",
        html_text=body + f'\n<ol class="apa">{sentences}</ol>',
    )


_EXPORTS = {
    R_SCRIPT: "R script: the paper's ANOVA with afex (and the CLMM with ordinal) from the survey's responses",
    SAV_LONG: "SPSS: the responses, one row per rating, with variable and value labels",
    SAV_WIDE: "SPSS: one row per respondent, a column per statement and video",
}


def _exports(results: _Results) -> Table | None:
    """Links to the R script and the SPSS files, copied into the page's assets."""
    present = [name for name in _EXPORTS if (results.folder / name).is_file()]
    if not present:
        return None
    target = results.assets / "exports"
    target.mkdir(parents=True, exist_ok=True)
    for name in present:
        shutil.copyfile(results.folder / name, target / name)
    frame = pd.DataFrame({"file": present, "what": [_EXPORTS[name] for name in present]})
    rows = "".join(
        f'<tr><td><a href="assets/exports/{html.escape(name)}"><code>{html.escape(name)}</code></a></td>'
        f"<td>{html.escape(_EXPORTS[name])}</td></tr>"
        for name in present
    )
    return results.tables.add(
        "exports",
        frame,
        f"Exports for co-authors who work in R or SPSS (Rscript {R_SCRIPT} writes anova_r.csv into the working "
        "directory; a responses file as its argument replaces the run's).",
        html_text=f"<table><thead><tr><th>file</th><th>what</th></tr></thead><tbody>{rows}</tbody></table>",
    )


def _design_sentence(results: _Results) -> str:
    plan, meta = results.plan, results.meta
    within, between = plan.factors.within, plan.factors.between
    groups = ", ".join(f"{n} {between.levels.get(k, k).lower()}" for k, n in meta.subjects.items())
    return (
        f"Two-way mixed ANOVA per {results.by} ({meta.n_subjects} respondents: {groups}): {within.title} "
        f"within subjects, {between.title} between subjects; {results.ss_name} sums of squares"
        + (" (as SPSS, JASP and R's afex report them)" if meta.ss_type == 3 else "")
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
    return results.add(
        method,
        results.load(method),
        f"{method.capitalize()} correction across the {n_items} {results.by}s, each effect a family.",
        p={"p_unc": "p", "p_corr": f"p ({method})"},
        headers={"m": "family size"},
    )


def _nonparametric(results: _Results) -> Table:
    within, between = results.plan.factors.within, results.plan.factors.between
    return results.add(
        "nonparametric",
        results.load("nonparametric"),
        f"Rank-based checks per {results.by}: Wilcoxon signed-rank for {within.title.lower()}, "
        f"Mann-Whitney U for {between.title.lower()} (on each respondent's mean over the two videos); rbc: "
        "rank-biserial correlation.",
        p={"p_unc": "p"},
        digits={"rbc": 2, "cles": 2},
    )


def _subscales(results: _Results, config: ReliabilityTest) -> tuple[dict[str, str], list[Table]]:
    """Reliability, the subscale point plot, the subscale ANOVA and cells (``config``: the plan's reliability)."""
    plan = results.plan
    within, between = plan.factors.within, plan.factors.between
    reliability = results.load("reliability", by_as_text=False)
    extras = [
        results.add(
            "reliability",
            reliability,
            f"Cronbach's alpha of each subscale per {within.title.lower()}, with its "
            f"{config.ci:.0%} confidence interval.",
            digits={"alpha": 2, "ci_low": 2, "ci_high": 2},
        )
    ]
    sub_cells = results.load("subscale_cells", by_as_text=False)
    sub_anova = results.load("subscale_anova", by_as_text=False)
    subscales = list(config.subscales)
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
        results.add(
            "subscale_anova",
            sub_anova,
            f"Mixed ANOVA of the subscale scores ({results.ss_name}).",
            ["subscale", "source", "df1", "df2", "f", "p_unc", "np2"],
            p={"p_unc": "p"},
            digits={"np2": 3, "f": 3},
            headers={"np2": "partial η²", "f": "F"},
        )
    )
    cells_caption = "Subscale scores: mean, SD and n per cell."
    extras.append(results.add("subscale_cells", sub_cells, cells_caption, digits={"mean": 2, "sd": 2}))
    return figure, extras


def _power(results: _Results, power: PowerSettings, anova: pd.DataFrame) -> Table:
    """Respondents needed for the target power, with the power at the observed sample size."""
    by = results.by
    summary = results.load("power_summary")
    curve = results.load("power")
    at_observed = f"power at n = {power.observed_n}"
    shown = summary.assign(
        n_required=[
            ("> " + str(int(n_max))) if not np.isfinite(n) else str(int(n))
            for n, n_max in zip(summary["n_required"], summary["largest_n"], strict=True)
        ]
    )
    observed = curve[curve["n_total"] == power.observed_n][[by, "effect", "power"]].rename(
        columns={"power": at_observed}
    )
    shown = shown.merge(observed, on=[by, "effect"], how="left").merge(
        anova[[by, "effect", "np2"]].rename(columns={"np2": "observed partial η²"}), on=[by, "effect"], how="left"
    )
    return results.add(
        "power",
        curve,
        f"Simulated power: respondents needed for {power.target:.0%} power at the observed "
        f"effects ({power.simulations} simulated studies per size; {power.simulator}; sizes split between "
        "the groups as in the data). Power at observed effects is post hoc: it says what a replication "
        "would need if the effects observed here were the true ones.",
        [by, "source", "observed partial η²", "n_required", at_observed],
        rows=shown,
        digits={"observed partial η²": 3},
        formats={at_observed: percent(0)},
        headers={"n_required": f"respondents for {power.target:.0%} power"},
    )
