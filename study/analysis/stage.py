"""The analysis stage: reads the survey's responses, writes the plan's tables."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from study.analysis._analyse import analyse
from study.analysis.config import AnalysisConfig
from study.analysis.plan import AnalysisPlan, load_plan
from study.analysis.power import required_sizes, simulate_power, split_sizes
from study.analysis.responses import dependent_variable_order, read_responses
from study.analysis.simulator import observed_simulator
from study.analysis.tables import table2_html
from study.context import StageContext
from study.errors import ProtocolError

FLOAT_FORMAT = "%.10g"


def run(config: AnalysisConfig, ctx: StageContext) -> str:
    plan_path = Path(config.plan)
    if not plan_path.is_absolute():
        raise ProtocolError(f"analysis.plan: {plan_path} is relative; load the protocol with load_protocol")
    plan = load_plan(plan_path)
    survey = Path(ctx.inputs["survey"])
    responses_path = survey / "responses.csv"
    data = read_responses(responses_path, plan)
    out = Path(ctx.output)

    with ctx.progress.task("analysis: ANOVA and tables") as task:
        tables = analyse(data, plan)
        task.advance()
    for name, table in tables.items():
        table.to_csv(out / f"{name}.csv", index=False, float_format=FLOAT_FORMAT)
    (out / "table2.html").write_text(table2_html(tables["table2"], plan) + "\n", encoding="utf-8")

    between = plan.factors.between
    subjects = data.drop_duplicates(plan.subject)[between.name].value_counts()
    counts = {level: int(subjects.get(level, 0)) for level in between.levels}
    power_info: dict[str, Any] | None = None
    if plan.tests.power is not None:
        power_info = _power(data, plan, counts, ctx, out)

    by = plan.dependent_variables.by
    anova = tables["anova"]
    significant = {
        effect: int((anova.loc[anova["effect"] == effect, "p_unc"] < plan.alpha).sum())
        for effect in ("within", "between", "interaction")
    }
    meta = {
        "plan": {"name": plan.name, "file": str(plan_path), "description": plan.description},
        "ss_type": plan.tests.mixed_anova.ss_type,
        "alpha": plan.alpha,
        "responses": str(responses_path),
        "source": _response_source(data, survey),
        "subjects": counts,
        "n_subjects": int(sum(counts.values())),
        "dependent_variables": dependent_variable_order(data, plan),
        "significant": significant,
        "corrections": list(plan.corrections),
        "tables": sorted([f"{name}.csv" for name in tables] + (["power.csv", "power_summary.csv"] if power_info else [])),
        "power": power_info,
        "factors": {
            "within": plan.factors.within.model_dump(),
            "between": plan.factors.between.model_dump(),
        },
        "by": by,
    }
    (out / "analysis.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    within = plan.factors.within
    group_text = ", ".join(f"{n} {level}" for level, n in counts.items())
    return (
        f"{sum(counts.values())} respondents ({group_text}), {len(meta['dependent_variables'])} {by}s, "
        f"Type {'III' if plan.tests.mixed_anova.ss_type == 3 else 'II'}: p < {plan.alpha:g} for "
        f"{within.name} {significant['within']}, {between.name} {significant['between']}, "
        f"interaction {significant['interaction']}"
    )


def _power(data: pd.DataFrame, plan: AnalysisPlan, counts: dict[str, int], ctx: Any, out: Path) -> dict[str, Any]:
    config = plan.tests.power
    n_observed = sum(counts.values())
    shares = {level: n / n_observed for level, n in counts.items()}
    sizes = sorted(set(config.sizes) | {n_observed})
    split = split_sizes(sizes, shares)
    simulate, description = observed_simulator(data, plan)
    with ctx.progress.task("analysis: simulated power", total=len(split) * config.simulations) as task:
        power = simulate_power(simulate, plan, split, config.simulations, ctx.seed, progress=task.advance)
    summary = required_sizes(power, plan, config.target)
    power.to_csv(out / "power.csv", index=False, float_format=FLOAT_FORMAT)
    summary.to_csv(out / "power_summary.csv", index=False, float_format=FLOAT_FORMAT)
    return {"target": config.target, "simulations": config.simulations, "sizes": sizes,
            "observed_n": n_observed, "simulator": description}


def _response_source(data: pd.DataFrame, survey: Path) -> str:
    """``simulated``, ``recorded`` or ``mixed``, from the response table or the survey stage's notes."""
    # The survey's export says per respondent: simulate, web or import.
    if "source" in data.columns:
        kinds = {"simulate": "simulated", "simulated": "simulated", "web": "recorded", "import": "recorded",
                 "recorded": "recorded"}
        values = {kinds.get(v, v) for v in data["source"].astype(str).str.strip() if v}
        if values:
            return values.pop() if len(values) == 1 else "mixed"
    for name in ("survey.json", "summary.json", "meta.json"):
        path = survey / name
        if path.is_file():
            try:
                info = json.loads(path.read_text())
            except json.JSONDecodeError:
                continue
            for key in ("source", "respondents_source", "mode"):
                value = info.get(key) if isinstance(info, dict) else None
                if isinstance(value, str) and value:
                    return value
    return "unknown"


__all__ = ["run"]
