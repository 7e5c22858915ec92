"""A-priori power and sample size of the mixed ANOVA by the noncentral F distribution.

Before any respondent is recorded: how many respondents does each planned test
need, and what power do the planned ones give? The design is G*Power's
"ANOVA: repeated measures" family (Faul, Erdfelder, Lang & Buchner 2007,
*Behavior Research Methods* 39, 175-191; the G*Power 3.1 manual, which calls
itself incomplete, has sections on the fixed-effects ANOVAs but none on these
three tests, so they are checked against published G*Power outputs, pingouin
and simulation instead): N respondents in k groups (the between factor), m measurements
each (the within factor), a correlation rho between a respondent's
measurements and a nonsphericity epsilon. With Cohen's f of the effect,

* between:      lambda = f^2 N m / (1 + (m - 1) rho),  df = (k - 1, N - k)
* within:       lambda = f^2 N m eps / (1 - rho),      df = ((m - 1) eps, (N - k)(m - 1) eps)
* interaction:  lambda = f^2 N m eps / (1 - rho),      df = ((k - 1)(m - 1) eps, (N - k)(m - 1) eps)

and power = P(F'(df1, df2, lambda) > F_crit(1 - alpha; df1, df2)) (scipy's
``ncf``). The between effect is exactly the one-way ANOVA of the respondents'
mean ratings, so with m = 1 it is R ``pwr``'s ``pwr.anova.test``.

Notes
-----
With unequal groups (the paper's 12 experts and 24 novices) the Type III test
of the within main effect compares the unweighted mean of the groups'
differences, with an exact noncentrality of delta_u^2 / (Var(d) sum(1 / n_l) / k^2);
G*Power, and so this module, weighs the groups by their size and leaves out
the factor k^2 / sum(1 / w_l) of the group shares w_l (8/9 at 1:2): its within
power is optimistic there. The between and interaction effects are exact for
any group sizes (tests/analysis/test_analysis_apriori.py checks all three
against simulation).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import reduce
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import optimize, stats

from study.analysis.apriori_plan import Assumption
from study.analysis.effects import EFFECTS, Effect
from study.analysis.plan import AnalysisPlan, CorrectionMethod

APRIORI_COLUMNS = (
    "effect",
    "source",
    "f",
    "pes",
    "correlation",
    "epsilon",
    "alpha",
    "n_planned",
    "power_planned",
    "n_required",
    "power_at_n_required",
    "f_detectable",
    "target",
)
"""Columns of :func:`apriori_table` after the dependent-variable column.

``f``: Cohen's f assumed (from the plan's f, pes or means); ``pes``: the same
as partial eta squared (G*Power's, f^2 / (1 + f^2)); ``alpha``: the alpha of
each test after the plan's correction (:func:`per_test_alpha`); ``n_planned``:
the protocol's respondents; ``power_planned``: the power they give;
``n_required``: the smallest total in the planned group ratio reaching
``target`` (NaN where none up to the plan's ``largest_n`` does);
``f_detectable``: the sensitivity, the smallest f the planned respondents
detect with the target power.
"""


@dataclass(frozen=True)
class Design:
    """The design a power is computed for.

    Attributes
    ----------
    groups : int
        k, the levels of the between factor.
    measurements : int
        m, the levels of the within factor.
    correlation : float
        rho, between a subject's measurements.
    epsilon : float
        The nonsphericity correction of the within effects (1: sphericity).
    """

    groups: int
    measurements: int
    correlation: float = 0.5
    epsilon: float = 1.0


def noncentrality(effect: Effect, f: float, n_total: float, design: Design) -> tuple[float, float, float]:
    """G*Power's (lambda, df1, df2) of one effect of the repeated-measures ANOVA.

    Examples
    --------
    The G*Power output of Superpower issue #51 (within factors, f = 0.1, 1 group,
    2 measurements, rho = 0.5, N = 199): lambda = 7.96, df 1 and 198.

    >>> noncentrality("within", 0.1, 199, Design(groups=1, measurements=2))
    (7.96..., 1.0, 198.0)
    """
    lam, df1, df2 = _noncentrality(effect, np.asarray(f, float), np.asarray(n_total, float), design)
    return float(lam), float(df1), float(df2)


def _noncentrality(
    effect: Effect, f: np.ndarray, n_total: np.ndarray, design: Design
) -> tuple[np.ndarray, float, np.ndarray]:
    k, m, rho, eps = design.groups, design.measurements, design.correlation, design.epsilon
    if effect == "between":
        return f**2 * n_total * m / (1 + (m - 1) * rho), float(k - 1), n_total - k
    lam = f**2 * n_total * m * eps / (1 - rho)
    df1 = (m - 1) * eps if effect == "within" else (k - 1) * (m - 1) * eps
    return lam, float(df1), (n_total - k) * (m - 1) * eps


def rm_power(
    effect: Effect, f: float | np.ndarray, n_total: float | np.ndarray, design: Design, alpha: float
) -> np.ndarray:
    """Power of one effect at total sample size(s) ``n_total`` (numpy broadcasting over f and N).

    Examples
    --------
    G*Power 3.1 manual, one-way ANOVA example (10 groups, f = 0.25, alpha 0.05,
    N = 390): actual power 0.952363; the between effect with one measurement is
    that test.

    >>> round(float(rm_power("between", 0.25, 390, Design(groups=10, measurements=1), 0.05)), 6)
    0.952363
    """
    lam, df1, df2 = _noncentrality(effect, np.asarray(f, float), np.asarray(n_total, float), design)
    ok = df2 > 0
    safe = np.where(ok, df2, 1.0)
    critical = stats.f.isf(alpha, df1, safe)
    power = stats.ncf.sf(critical, df1, safe, lam)
    return np.where(ok, power, np.nan)


def allocation_step(planned: Sequence[int]) -> int:
    """The smallest total that splits in the planned group ratio (12 and 24 -> 3).

    Examples
    --------
    >>> allocation_step([12, 24]), allocation_step([15]), allocation_step([10, 0])
    (3, 1, 1)
    """
    counts = [int(c) for c in planned if c > 0]
    if not counts:
        return 1
    unit = reduce(math.gcd, counts)
    return sum(counts) // unit if len(counts) == len(planned) else 1


def required_total(
    effect: Effect, f: float, design: Design, alpha: float, target: float, step: int, largest: int
) -> tuple[float, float]:
    """The smallest total N (a multiple of ``step``, each group at least 2) reaching ``target``, and its power.

    (NaN, NaN) where none up to ``largest`` does. Power rises with N, so the
    first total at or above the target is the answer.

    Examples
    --------
    G*Power 3.1 manual, one-way ANOVA example (10 groups, f = 0.25, alpha 0.05,
    power 0.95): total sample size 390, actual power 0.952363.

    >>> n, power = required_total("between", 0.25, Design(10, 1), 0.05, 0.95, step=10, largest=2000)
    >>> int(n), round(power, 6)
    (390, 0.952363)
    """
    smallest = max(step, design.groups * 2)
    start = math.ceil(smallest / step) * step
    sizes = np.arange(start, largest + 1, step, dtype=float)
    if f <= 0 or len(sizes) == 0:
        return math.nan, math.nan
    power = rm_power(effect, f, sizes, design, alpha)
    reached = np.flatnonzero(power >= target)
    if len(reached) == 0:
        return math.nan, math.nan
    return float(sizes[reached[0]]), float(power[reached[0]])


def detectable_f(effect: Effect, n_total: float, design: Design, alpha: float, target: float) -> float:
    """Sensitivity: the smallest Cohen's f detected with power ``target`` at ``n_total`` (NaN: too few subjects).

    Examples
    --------
    G*Power's sensitivity output in Superpower issue #9 (within-between
    interaction, 2 groups, 2 measurements, rho 0.5, N = 150, power 0.95): f = 0.1481313.

    >>> round(detectable_f("interaction", 150, Design(2, 2), 0.05, 0.95), 7)
    0.1481313
    """
    if n_total - design.groups <= 0:
        return math.nan

    def gap(f: float) -> float:
        return float(rm_power(effect, f, n_total, design, alpha)) - target

    high = 1.0
    while gap(high) < 0:
        high *= 2
        if high > 1e3:
            return math.nan
    return float(optimize.brentq(gap, 1e-9, high, xtol=1e-12))


def effects_from_means(
    means: Mapping[str, Mapping[str, float]], sd: float, shares: Mapping[str, float]
) -> dict[Effect, float]:
    """Cohen's f of each effect from expected cell means (within level -> between level -> mean) and one SD.

    G*Power's f = sigma_m / sigma: the SD of the effect's means over the SD of
    one rating. The marginal means weigh the groups by their planned shares
    (so the between and interaction f are those the noncentralities need for
    any group sizes).

    Examples
    --------
    Two groups of equal size, the second within level one point higher for both, SD 1:

    >>> f = effects_from_means({"a": {"n": 3, "e": 3}, "b": {"n": 4, "e": 4}}, 1.0, {"n": 0.5, "e": 0.5})
    >>> f["within"], f["between"], f["interaction"]
    (0.5, 0.0, 0.0)
    """
    groups = list(shares)
    weights = np.array([shares[g] for g in groups], float)
    weights = weights / weights.sum()
    cells = np.array([[means[level][g] for g in groups] for level in means], float)  # (m, k)
    group_means = cells.mean(axis=0)
    level_means = cells @ weights
    grand = float(group_means @ weights)
    residual = cells - group_means[None, :] - level_means[:, None] + grand
    return {
        "within": math.sqrt(float(np.mean((level_means - grand) ** 2))) / sd,
        "between": math.sqrt(float(weights @ (group_means - grand) ** 2)) / sd,
        "interaction": math.sqrt(float((residual**2).mean(axis=0) @ weights)) / sd,
    }


def per_test_alpha(alpha: float, corrections: Sequence[CorrectionMethod], family: int, adjust: str = "plan") -> float:
    """The alpha each test is powered at, given the plan's corrections across ``family`` statements.

    Holm's procedure rejects a hypothesis at its first step only below alpha/m
    and at its last at alpha; which step a statement meets depends on the other
    statements' p-values, unknown in advance. The strictest step (Bonferroni's
    alpha/m; Sidak's 1 - (1 - alpha)^(1/m) for the Sidak methods; Benjamini-
    Hochberg's first step is alpha/m too) gives a lower bound of the power
    under the correction for every statement: conservative, never optimistic.

    Examples
    --------
    >>> per_test_alpha(0.05, ["holm"], 10), round(per_test_alpha(0.05, ["sidak"], 10), 6), per_test_alpha(0.05, [], 10)
    (0.005, 0.005116, 0.05)
    """
    if adjust == "none" or not corrections or family <= 1:
        return alpha
    if corrections[0] in ("sidak", "holm-sidak"):
        return 1 - (1 - alpha) ** (1 / family)
    return alpha / family


def _sources(plan: AnalysisPlan) -> dict[Effect, str]:
    within, between = plan.factors.within.name, plan.factors.between.name
    return {"within": within, "between": between, "interaction": f"{within} * {between}"}


def _effect_sizes(assumption: Assumption, shares: Mapping[str, float]) -> dict[Effect, float]:
    if assumption.means is not None and assumption.sd is not None:
        return effects_from_means(assumption.means, assumption.sd, shares)
    found = {effect: assumption.effect_f(effect) for effect in EFFECTS}
    return {effect: f for effect, f in found.items() if f is not None}


def apriori_table(plan: AnalysisPlan, items: Sequence[str], planned: Mapping[str, int]) -> pd.DataFrame:
    """A-priori power, required N and sensitivity per dependent variable and effect.

    Parameters
    ----------
    plan : AnalysisPlan
        Its ``apriori`` section, factors, alpha and corrections.
    items : sequence of str
        The dependent variables the plan analyses (the family of the correction).
    planned : mapping of str to int
        Planned subjects per between level (the protocol's respondents).

    Returns
    -------
    DataFrame
        The ``by`` column, then :data:`APRIORI_COLUMNS`; a statement without an
        assumption (neither its own nor ``default``) has no rows.

    Examples
    --------
    >>> from study.analysis.plan import two_by_two
    >>> plan = two_by_two(between=("novice", "expert"), apriori={"statements": {"default": {"f": 0.25}}})
    >>> table = apriori_table(plan, ["s1"], {"novice": 24, "expert": 12})
    >>> table[["effect", "n_required"]].values.tolist()
    [['within', 36.0], ['between', 99.0], ['interaction', 36.0]]
    """
    config = plan.apriori
    if config is None:
        raise ValueError("the plan has no apriori section")
    by = plan.dependent_variables.by
    levels = list(plan.factors.between.levels)
    counts = [int(planned.get(level, 0)) for level in levels]
    n_planned = sum(counts)
    total = n_planned or 1
    shares = {level: (c / total if n_planned else 1 / len(levels)) for level, c in zip(levels, counts, strict=True)}
    step = allocation_step(counts)
    alpha = per_test_alpha(plan.alpha, plan.corrections, len(items), config.adjust)
    sources = _sources(plan)
    rows = []
    for item in items:
        assumption = config.assumption(item)
        if assumption is None:
            continue
        design = Design(len(levels), len(plan.factors.within.levels), assumption.correlation, assumption.epsilon)
        for effect, f in _effect_sizes(assumption, shares).items():
            n_required, power_required = required_total(effect, f, design, alpha, config.target, step, config.largest_n)
            rows.append(
                {
                    by: item,
                    "effect": effect,
                    "source": sources[effect],
                    "f": f,
                    "pes": f**2 / (1 + f**2),
                    "correlation": assumption.correlation,
                    "epsilon": assumption.epsilon,
                    "alpha": alpha,
                    "n_planned": n_planned,
                    "power_planned": float(rm_power(effect, f, n_planned, design, alpha)) if f > 0 else alpha,
                    "n_required": n_required,
                    "power_at_n_required": power_required,
                    "f_detectable": detectable_f(effect, n_planned, design, alpha, config.target),
                    "target": config.target,
                }
            )
    return pd.DataFrame(rows, columns=[by, *APRIORI_COLUMNS])


def power_curves(table: pd.DataFrame, plan: AnalysisPlan, sizes: Sequence[int]) -> pd.DataFrame:
    """Power against total N for every row of :func:`apriori_table` (the curves the report draws).

    Returns
    -------
    DataFrame
        The ``by`` column, ``effect``, ``n_total`` and ``power``.
    """
    by = plan.dependent_variables.by
    k, m = len(plan.factors.between.levels), len(plan.factors.within.levels)
    grid = np.asarray(sizes, float)
    frames = []
    for row in table.itertuples(index=False):
        record = row._asdict()
        design = Design(k, m, float(record["correlation"]), float(record["epsilon"]))
        power = rm_power(record["effect"], float(record["f"]), grid, design, float(record["alpha"]))
        curve = {by: record[by], "effect": record["effect"], "n_total": grid.astype(int), "power": power}
        frames.append(pd.DataFrame(curve))
    if not frames:
        return pd.DataFrame(columns=[by, "effect", "n_total", "power"])
    return pd.concat(frames, ignore_index=True)


@dataclass(frozen=True)
class AprioriResult:
    """The a-priori power of a plan's statements: the table and the curves behind its figure.

    Attributes
    ----------
    table : DataFrame
        :func:`apriori_table`'s rows.
    curves : DataFrame
        :func:`power_curves` over :func:`curve_sizes`.
    """

    table: pd.DataFrame
    curves: pd.DataFrame


def curve_sizes(table: pd.DataFrame, planned: Sequence[int], largest: int) -> list[int]:
    """The totals a power curve is drawn at: the planned ratio's multiples up to past the largest N needed.

    Examples
    --------
    >>> table = pd.DataFrame({"n_required": [60.0, float("nan")]})
    >>> sizes = curve_sizes(table, [12, 24], 2000)
    >>> sizes[:3], sizes[-1]
    ([6, 9, 12], 75)
    """
    step = allocation_step(planned)
    needed = pd.to_numeric(table["n_required"], errors="coerce").max() if len(table) else math.nan
    top = max(2 * sum(planned), 1.25 * needed if np.isfinite(needed) else 0)
    top = min(int(top), largest)
    start = math.ceil(max(step, 2 * max(1, len(planned))) / step) * step
    return list(range(start, max(top, start) + 1, step))


def apriori_power(plan: AnalysisPlan, items: Sequence[str], planned: Mapping[str, int]) -> AprioriResult:
    """:func:`apriori_table` and its curves, as ``study power`` writes them and the report shows them."""
    if plan.apriori is None:
        raise ValueError(f"analysis plan {plan.name} has no apriori section")
    table = apriori_table(plan, items, planned)
    counts = [int(planned.get(level, 0)) for level in plan.factors.between.levels]
    return AprioriResult(table, power_curves(table, plan, curve_sizes(table, counts, plan.apriori.largest_n)))


def curve_figure(result: AprioriResult, plan: AnalysisPlan, path: Path) -> Path:
    """Power against total respondents, one panel per effect, one line per distinct assumption; an SVG.

    Statements with the same assumption (the same f, correlation, epsilon and
    alpha) share one line, labelled with their ids; the dashed lines are the
    target power and the planned respondents.
    """
    import matplotlib.pyplot as plt  # deferred: pyplot, which only a figure needs

    from study._svg import label_panels, save_svg, svg_style

    by = plan.dependent_variables.by
    table, curves = result.table, result.curves
    effects = [e for e in EFFECTS if e in set(table["effect"])]
    titles = {"within": plan.factors.within.title, "between": plan.factors.between.title}
    titles["interaction"] = f"{titles['within']} x {titles['between']}"
    with svg_style():
        figure, axes = plt.subplots(1, max(1, len(effects)), figsize=(3.4 * max(1, len(effects)), 3.0), squeeze=False)
        for ax, effect in zip(axes.flat, effects, strict=False):
            rows = table[table["effect"] == effect]
            keys = ["f", "correlation", "epsilon", "alpha"]
            for _, group in rows.groupby(keys, sort=False):
                label = _label(list(group[by]))
                first = group[by].iloc[0]
                curve = curves[(curves[by] == first) & (curves["effect"] == effect)]
                ax.plot(
                    curve["n_total"], curve["power"], linewidth=1.4, label=f"{label} (f = {group['f'].iloc[0]:.3g})"
                )
            ax.axhline(float(rows["target"].iloc[0]), color="#888888", linestyle="--", linewidth=0.8)
            ax.axvline(float(rows["n_planned"].iloc[0]), color="#c2571a", linestyle=":", linewidth=1)
            ax.set_ylim(0, 1)
        label_panels(figure, axes, [titles[effect] for effect in effects], "respondents (total)", "power")
    return save_svg(figure, path)


def _label(items: list[str]) -> str:
    """Statement ids for a legend: all of them when few, else the first and last."""
    return ", ".join(items) if len(items) <= 3 else f"{items[0]} .. {items[-1]} ({len(items)})"
