"""The analysis stage: reads the survey's responses, writes the plan's tables."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from study.analysis._analyse import analyse
from study.analysis.config import AnalysisConfig
from study.analysis.exclusions import apply_exclusions
from study.analysis.files import ANALYSIS_JSON
from study.analysis.meta import PowerSettings
from study.analysis.outputs import write_extras, write_table2_html, write_tables
from study.analysis.plan import AnalysisPlan, load_plan
from study.analysis.responses import read_responses
from study.analysis.run_meta import analysis_meta, beyond_settings, summary_line
from study.analysis.simulator import observed_power
from study.context import StageContext
from study.errors import ProtocolError
from study.survey.files import responses_file

__all__ = ["run"]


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
    write_tables(tables, ctx.output)
    write_table2_html(tables["table2"], plan, ctx.output)
    excluded = sorted(set(everyone[plan.subject]) - set(data[plan.subject]))
    extras = write_extras(tables, plan, data, responses, ctx.output, excluded)
    power = _power(data, plan, ctx)
    meta = analysis_meta(plan, plan_path, responses, data, tables, power, beyond_settings(plan, extras), flow)
    (ctx.output / ANALYSIS_JSON).write_text(meta.to_json(), encoding="utf-8")
    return summary_line(plan, meta)


def _power(data: pd.DataFrame, plan: AnalysisPlan, ctx: StageContext) -> PowerSettings | None:
    """The simulated power tables where the plan asks for them; their settings."""
    if plan.tests.power is None:
        return None
    result = observed_power(data, plan, plan.tests.power, ctx.seed, ctx.progress)
    write_tables({"power": result.power, "power_summary": result.summary}, ctx.output)
    return result.settings
