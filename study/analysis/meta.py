"""What ``analysis.json`` records of a run of the analysis stage, as typed records.

:class:`AnalysisMeta` is written field by field, in its fields' order, as the JSON mapping
(:meth:`AnalysisMeta.to_json`) that :func:`study.analysis.files.load_meta` reads back as the same
record; the report and ``study report``'s comparison read its attributes.
:mod:`study.analysis.run_meta` builds it from the plan, the data and the tables.
"""

from __future__ import annotations

from dataclasses import dataclass

from study._records import record_json
from study.analysis.exclusions import RespondentFlow


@dataclass(frozen=True)
class PlanRecord:
    """Which analysis plan ran."""

    name: str
    """The plan's ``name``."""
    file: str
    """The plan's file, absolute."""
    description: str
    """The plan's ``description``."""


@dataclass(frozen=True)
class PowerSettings:
    """How the simulated power (the ``power`` and ``power_summary`` tables) was computed."""

    target: float
    """The power a sample size must reach (``power_summary``)."""
    simulations: int
    """Simulated studies per sample size."""
    sizes: list[int]
    """The total sample sizes simulated: the plan's and the observed one."""
    observed_n: int
    """The respondents analysed."""
    simulator: str
    """How the simulated respondents were drawn (:func:`study.analysis.simulator.observed_simulator`)."""


@dataclass(frozen=True)
class BeyondSettings:
    """The settings of the analyses beyond the paper that ran (None where one did not), and their extra files."""

    effect_sizes_ci: float | None
    """The confidence level of partial eta squared's interval."""
    sphericity_correction: str | None
    """``GG``, ``HF`` or ``none``; None with two within levels (nothing to correct)."""
    pairwise_adjust: str | None
    """The pairwise comparisons' correction."""
    art: bool
    """Whether the aligned rank transform ANOVA ran."""
    crossover: dict[str, object] | None
    """The crossover's columns (:class:`study.analysis.plan.CrossoverTest`)."""
    bayes_r: float | None
    """The Cauchy prior's scale of the Bayes factors."""
    assumptions: dict[str, object] | None
    """The assumption checks' settings (:class:`study.analysis.plan.AssumptionsTest`)."""
    files: list[str]
    """The files written beyond the tables (APA text, Q-Q plot, R script, SPSS files)."""


@dataclass(frozen=True)
class AnalysisMeta:
    """``analysis.json``: the plan, the design, what was significant and which tables hold it."""

    plan: PlanRecord
    """The plan that ran."""
    ss_type: int
    """The ANOVA's sums of squares, Type 2 or 3."""
    alpha: float
    """The plan's significance level."""
    responses: str
    """The survey's response table the stage read."""
    source: str
    """``simulated``, ``recorded``, ``mixed`` or ``unknown`` (:func:`study.analysis.run_meta.response_source`)."""
    subjects: dict[str, int]
    """Respondents analysed per between level, in the plan's order."""
    n_subjects: int
    """Respondents analysed."""
    dependent_variables: list[str]
    """The dependent variables, in table order."""
    significant: dict[str, int]
    """Per effect (:data:`study.analysis.effects.EFFECTS`), the dependent variables at p < alpha (uncorrected)."""
    corrections: list[str]
    """The plan's corrections across the dependent variables."""
    tables: list[str]
    """The table files written, sorted."""
    power: PowerSettings | None
    """The simulated power's settings, None where the plan asks for none."""
    factors: dict[str, dict[str, object]]
    """The plan's ``within`` and ``between`` factors."""
    by: str
    """The dependent-variable column (``statement``)."""
    beyond: BeyondSettings
    """The analyses beyond the paper."""
    respondent_flow: RespondentFlow
    """Started, completed, excluded per rule and analysed (:func:`study.analysis.exclusions.apply_exclusions`)."""

    def to_json(self) -> str:
        """The record as ``analysis.json``'s text: an indented JSON mapping, the fields in order."""
        return record_json(self)
