"""The analysis stage: reads the survey's responses, writes the plan's tables."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from study.analysis._analyse import analyse
from study.analysis.apa import apa_text
from study.analysis.assumptions import qq_plot
from study.analysis.config import AnalysisConfig
from study.analysis.exclusions import apply_exclusions
from study.analysis.exports import write_r_script, write_sav
from study.analysis.files import (
    ANALYSIS_JSON,
    APA_TXT,
    QQ_SVG,
    R_SCRIPT,
    SAV_LONG,
    SAV_WIDE,
    TABLE2_HTML,
    table_file,
)
from study.analysis.plan import AnalysisPlan, load_plan
from study.analysis.power import required_sizes, simulate_power, split_sizes
from study.analysis.responses import dependent_variable_order, read_responses
from study.analysis.simulator import observed_simulator
from study.analysis.tables import table2_html
from study.context import StageContext
from study.errors import ProtocolError
from study.survey.files import responses_file

__all__ = ["response_source", "run"]

FLOAT_FORMAT = "%.10g"

# How the survey's export names the origin of each respondent (storage: simulate, web, import).
_SOURCES = {
    "simulate": "simulated",
    "simulated": "simulated",
    "web": "recorded",
    "import": "recorded",
    "recorded": "recorded",
}


def run(config: AnalysisConfig, ctx: StageContext) -> str:
    """The analysis stage: every table of the protocol's analysis plan, from the survey's responses.

    Parameters
    ----------
    config : AnalysisConfig
        The protocol's ``analysis`` section (the plan's file).
    ctx : StageContext
        ``ctx.inputs["survey"]`` holds the long response table; the tables go to ``ctx.output``.

    Returns
    -------
    str
        One line: respondents per group, dependent variables, and how many effects reach p < alpha.

    Raises
    ------
    ProtocolError
        If the plan's path was not resolved against a protocol file.
    DataError
        If the responses do not fit the plan (see :func:`study.analysis.read_responses`).
    """
    plan_path = Path(config.plan)
    if not plan_path.is_absolute():
        raise ProtocolError(f"analysis.plan: {plan_path} is relative; load the protocol with load_protocol")
    plan = load_plan(plan_path)
    responses = responses_file(ctx.inputs["survey"])
    everyone = read_responses(responses, plan)
    data, flow = apply_exclusions(everyone, plan, ctx.inputs["survey"])

    with ctx.progress.task("analysis: ANOVA and tables") as task:
        tables = analyse(data, plan)
        task.advance()
    _write_tables(tables, plan, ctx.output)
    excluded = sorted(set(everyone[plan.subject]) - set(data[plan.subject]))
    extras = _write_extras(tables, plan, data, responses, ctx.output, excluded)
    counts = _subjects(data, plan)
    power = _power(data, plan, counts, ctx) if plan.tests.power is not None else None
    meta = _meta(plan, plan_path, responses, data, tables, counts, power)
    meta["beyond"] = _beyond_meta(plan, extras)
    meta["respondent_flow"] = flow
    (ctx.output / ANALYSIS_JSON).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return _summary_line(plan, meta)


def _write_tables(tables: dict[str, pd.DataFrame], plan: AnalysisPlan, out: Path) -> None:
    for name, table in tables.items():
        table.to_csv(out / table_file(name), index=False, float_format=FLOAT_FORMAT)
    (out / TABLE2_HTML).write_text(table2_html(tables["table2"], plan) + "\n", encoding="utf-8")


def _write_extras(
    tables: dict[str, pd.DataFrame],
    plan: AnalysisPlan,
    data: pd.DataFrame,
    responses: Path,
    out: Path,
    excluded: list[str],
) -> list[str]:
    """The files beyond the tables: APA text, the Q-Q plot, the R script and the SPSS files; their names."""
    written = []
    by = plan.dependent_variables.by
    if "apa" in tables:
        apa = tables["apa"]
        apa.attrs["ci"] = float(tables["effect_sizes"]["ci"].iloc[0])
        correction = plan.tests.sphericity.correction
        note = (
            f"Note. Within effects with {correction} correction of the degrees of freedom."
            if "sphericity" in tables and correction != "none"
            else ""
        )
        (out / APA_TXT).write_text(apa_text(apa, plan, note), encoding="utf-8")
        written.append(APA_TXT)
    if "residuals" in tables:
        items = dependent_variable_order(data, plan)
        titles = {item: f"{plan.dependent_variables.label} {i}" for i, item in enumerate(items, start=1)}
        qq_plot(tables["residuals"], by, items, titles, out / QQ_SVG)
        written.append(QQ_SVG)
    exports = plan.outputs.exports
    if exports is not None and exports.r_script:
        write_r_script(plan, data, responses, out, excluded, clmm=getattr(plan.tests, "clmm", None) is not None)
        written.append(R_SCRIPT)
    if exports is not None and exports.spss:
        write_sav(data, plan, out)
        written += [SAV_LONG, SAV_WIDE]
    return written


def _beyond_meta(plan: AnalysisPlan, files: list[str]) -> dict[str, Any]:
    """What ``analysis.json`` records of the analyses beyond the paper: their settings and extra files."""
    tests = plan.tests
    return {
        "effect_sizes_ci": tests.effect_sizes.ci if tests.effect_sizes is not None else None,
        "sphericity_correction": tests.sphericity.correction if len(plan.factors.within.levels) > 2 else None,
        "pairwise_adjust": tests.pairwise.adjust if tests.pairwise is not None else None,
        "art": tests.art is not None,
        "crossover": tests.crossover.model_dump() if tests.crossover is not None else None,
        "bayes_r": tests.bayes.r if tests.bayes is not None else None,
        "assumptions": tests.assumptions.model_dump() if tests.assumptions is not None else None,
        "files": files,
    }


def _subjects(data: pd.DataFrame, plan: AnalysisPlan) -> dict[str, int]:
    """Subjects per between level, in the plan's order."""
    between = plan.factors.between
    subjects = data.drop_duplicates(plan.subject)[between.name].value_counts()
    return {level: int(subjects.get(level, 0)) for level in between.levels}


def _power(data: pd.DataFrame, plan: AnalysisPlan, counts: dict[str, int], ctx: StageContext) -> dict[str, Any]:
    """Simulated power per sample size (``power`` and ``power_summary`` tables); returns its settings."""
    config = plan.tests.power
    n_observed = sum(counts.values())
    shares = {level: n / n_observed for level, n in counts.items()}
    sizes = sorted(set(config.sizes) | {n_observed})
    split = split_sizes(sizes, shares)
    simulate, description = observed_simulator(data, plan)
    with ctx.progress.task("analysis: simulated power", total=len(split) * config.simulations) as task:
        power = simulate_power(simulate, plan, split, config.simulations, ctx.seed, progress=task.advance)
    summary = required_sizes(power, plan, config.target)
    power.to_csv(ctx.output / table_file("power"), index=False, float_format=FLOAT_FORMAT)
    summary.to_csv(ctx.output / table_file("power_summary"), index=False, float_format=FLOAT_FORMAT)
    return {
        "target": config.target,
        "simulations": config.simulations,
        "sizes": sizes,
        "observed_n": n_observed,
        "simulator": description,
    }


def _meta(
    plan: AnalysisPlan,
    plan_path: Path,
    responses: Path,
    data: pd.DataFrame,
    tables: dict[str, pd.DataFrame],
    counts: dict[str, int],
    power: dict[str, Any] | None,
) -> dict[str, Any]:
    """What ``analysis.json`` records: the plan, the design, what was significant and which tables hold it."""
    anova = tables["anova"]
    significant = {
        effect: int((anova.loc[anova["effect"] == effect, "p_unc"] < plan.alpha).sum())
        for effect in ("within", "between", "interaction")
    }
    names = [*tables, *(("power", "power_summary") if power else ())]
    return {
        "plan": {"name": plan.name, "file": str(plan_path), "description": plan.description},
        "ss_type": plan.tests.mixed_anova.ss_type,
        "alpha": plan.alpha,
        "responses": str(responses),
        "source": response_source(data),
        "subjects": counts,
        "n_subjects": int(sum(counts.values())),
        "dependent_variables": dependent_variable_order(data, plan),
        "significant": significant,
        "corrections": list(plan.corrections),
        "tables": sorted(table_file(name) for name in names),
        "power": power,
        "factors": {
            "within": plan.factors.within.model_dump(),
            "between": plan.factors.between.model_dump(),
        },
        "by": plan.dependent_variables.by,
    }


def _summary_line(plan: AnalysisPlan, meta: dict[str, Any]) -> str:
    within, between = plan.factors.within, plan.factors.between
    counts, significant = meta["subjects"], meta["significant"]
    group_text = ", ".join(f"{n} {level}" for level, n in counts.items())
    return (
        f"{meta['n_subjects']} respondents ({group_text}), {len(meta['dependent_variables'])} "
        f"{plan.dependent_variables.by}s, Type {'III' if meta['ss_type'] == 3 else 'II'}: p < {plan.alpha:g} for "
        f"{within.name} {significant['within']}, {between.name} {significant['between']}, "
        f"interaction {significant['interaction']}"
    )


def response_source(data: pd.DataFrame) -> str:
    """``simulated``, ``recorded``, ``mixed`` or ``unknown``, from the responses' ``source`` column.

    The survey's export says per respondent whether it was simulated, entered
    in the web app or imported; a table without the column (one written by
    hand) is ``unknown``.

    Examples
    --------
    >>> response_source(pd.DataFrame({"source": ["simulate", "web"]}))
    'mixed'
    """
    if "source" not in data.columns:
        return "unknown"
    values = {_SOURCES.get(v, v) for v in data["source"].astype(str).str.strip() if v}
    if not values:
        return "unknown"
    return values.pop() if len(values) == 1 else "mixed"
