"""The analysis plan: which factors, dependent variables, tests and corrections.

A plan is a YAML file under ``analysis/`` (``analysis/paper.yaml`` is the
paper's, section 4.4 and Table 2); the protocol's ``analysis.plan`` points to
one. :func:`load_plan` validates it and refuses a malformed plan with one
:class:`~study.errors.ProtocolError` line naming the file, the line and the key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal, get_args

from pydantic import Field, field_validator, model_validator

from study._config import StrictModel
from study._yaml import load_yaml_model
from study.analysis.apriori_plan import AprioriPower

Probability = Annotated[float, Field(gt=0, lt=1)]

CorrectionMethod = Literal["holm", "bonferroni", "sidak", "holm-sidak", "fdr_bh", "fdr_by"]
"""A multiple-comparison correction a plan may name (statsmodels' ``multipletests`` methods)."""
CORRECTION_METHODS: tuple[CorrectionMethod, ...] = get_args(CorrectionMethod)


class Factor(StrictModel):
    """One factor of the design (the within factor may have more than two levels).

    ``levels`` maps each value as it appears in the response table to the
    label the tables and plots use; its order is the order of the table
    columns (the paper's Table 2: novices before experts, 2D before VR).
    """

    name: Annotated[str, Field(min_length=1)] = Field(description="Column of the response table that holds the factor.")
    label: str | None = Field(None, description="Name of the factor in tables (default: the column name).")
    levels: dict[str, str] = Field(description="Value in the response table -> label in tables, in table order.")

    @field_validator("levels", mode="before")
    @classmethod
    def _levels_as_text(cls, value: object) -> object:
        # YAML reads `1: ...` as an integer key; the response table's values are compared as text.
        if isinstance(value, dict):
            return {str(k): ("" if v is None else str(v)) or str(k) for k, v in value.items()}
        return value

    @field_validator("levels")
    @classmethod
    def _two_or_more_levels(cls, value: dict[str, str]) -> dict[str, str]:
        if len(value) < 2:
            raise ValueError(f"a factor needs at least 2 levels, got {len(value)}")
        return value

    @property
    def title(self) -> str:
        """The factor's name for tables."""
        return self.label or self.name.replace("_", " ").capitalize()


class Factors(StrictModel):
    """The within-subjects and the between-subjects factor."""

    within: Factor = Field(
        description="Within-subjects factor: every subject rates under every level (2 or more levels; with "
        "more than 2 the ANOVA adds Mauchly's test and the Greenhouse-Geisser and Huynh-Feldt corrections)."
    )
    between: Factor = Field(description="Between-subjects factor: each subject belongs to one of its 2 levels.")

    @model_validator(mode="after")
    def _distinct(self) -> Factors:
        if self.within.name == self.between.name:
            raise ValueError("the within and the between factor must be different columns")
        if len(self.between.levels) != 2:
            raise ValueError(f"between: the mixed ANOVA here takes exactly 2 levels, got {len(self.between.levels)}")
        return self


class DependentVariables(StrictModel):
    """Which column is scored and which column splits it into separate analyses."""

    column: str = Field("score", description="Column of the response table holding the score.")
    by: str = Field("statement", description="Column naming the dependent variable: one analysis per value.")
    include: Literal["all"] | Annotated[list[str], Field(min_length=1)] = Field(
        "all", description="The values of `by` to analyse, in table order, or `all` (natural order)."
    )
    label: str = Field("Statement", description="How tables name one dependent variable ('Statement 1').")

    @field_validator("include", mode="before")
    @classmethod
    def _ids_as_text(cls, value: object) -> object:
        if isinstance(value, list):
            return [str(v) for v in value]
        return value


class MixedAnovaTest(StrictModel):
    """The two-way mixed ANOVA per dependent variable (the paper's test)."""

    ss_type: Literal[2, 3] = Field(
        3,
        description="Sums of squares: 3 as SPSS, JASP and R's afex report them (default, exact for "
        "unbalanced designs such as 12 experts and 24 novices); 2 is pingouin.mixed_anova's.",
    )


class NonparametricTest(StrictModel):
    """Rank-based checks per dependent variable (beyond the paper)."""

    within: Literal["wilcoxon"] = Field(
        "wilcoxon", description="Paired test of the within factor: Wilcoxon signed-rank."
    )
    between: Literal["mann_whitney"] = Field(
        "mann_whitney", description="Test of the between factor on each subject's mean score: Mann-Whitney U."
    )


class ReliabilityTest(StrictModel):
    """Subscale scores and their internal consistency (beyond the paper)."""

    ci: Probability = Field(0.95, description="Confidence level of Cronbach's alpha's interval.")
    subscales: dict[str, Annotated[list[str], Field(min_length=2)]] = Field(
        description="Subscale name -> the dependent variables (values of `by`) it averages."
    )

    @field_validator("subscales", mode="before")
    @classmethod
    def _ids_as_text(cls, value: object) -> object:
        if isinstance(value, dict):
            return {str(k): [str(v) for v in items] if isinstance(items, list) else items for k, items in value.items()}
        return value


class PowerTest(StrictModel):
    """Simulation-based power of the design at the observed effects (beyond the paper)."""

    target: Probability = Field(0.8, description="The power sought: the report gives the smallest sample reaching it.")
    simulations: Annotated[int, Field(ge=10)] = Field(
        200, description="Simulated studies per sample size (200 gives power to about +-0.03)."
    )
    simulator: Literal["survey", "bootstrap"] = Field(
        "survey",
        description="How studies are simulated: `survey`, the survey stage's respondent model at the "
        "observed cell means and SDs; `bootstrap`, observed respondents resampled within their group.",
    )
    sizes: Annotated[list[Annotated[int, Field(ge=4)]], Field(min_length=1)] = Field(
        default_factory=lambda: [18, 36, 54, 72, 108, 144, 216, 288],
        description="Total numbers of subjects to simulate, split between the groups as in the data.",
    )

    @field_validator("sizes")
    @classmethod
    def _increasing(cls, value: list[int]) -> list[int]:
        if sorted(set(value)) != value:
            raise ValueError("sizes must be strictly increasing")
        return value


class EffectSizesTest(StrictModel):
    """Partial eta squared with its confidence interval and generalized eta squared (beyond the paper)."""

    ci: Probability = Field(
        0.9,
        description="Confidence level of partial eta squared's interval, by inverting the noncentral F "
        "(as R's effectsize and MBESS); 0.90 is the convention matching a test at alpha 0.05.",
    )


class SphericityTest(StrictModel):
    """What the ANOVA of a within factor with more than two levels reports (beyond the paper)."""

    correction: Literal["GG", "HF", "none"] = Field(
        "GG",
        description="The correction applied to the within effects' p in the ANOVA tables and APA text: "
        "Greenhouse-Geisser (afex's default), Huynh-Feldt or none; all three are in sphericity.csv.",
    )


class PairwiseTest(StrictModel):
    """Pairwise comparisons of the within levels, averaged over the between groups (beyond the paper)."""

    adjust: CorrectionMethod = Field(
        "holm", description="Correction across the pairs, as emmeans' pairs(..., adjust = 'holm')."
    )


class ArtTest(StrictModel):
    """The aligned rank transform ANOVA (Wobbrock et al., CHI 2011; ARTool's method; beyond the paper)."""


class CrossoverTest(StrictModel):
    """The 2 x 2 (AB/BA) crossover's sequence, period and treatment effects (Jones & Kenward; beyond the paper)."""

    sequence: str = Field("sequence", description="Column of the response table naming each subject's sequence.")
    period: str = Field("video_position", description="Column of the response table giving the period (1, 2).")


class ClmmTest(StrictModel):
    """The cumulative link mixed model of the ratings as ordinal (R's ordinal::clmm; beyond the paper)."""

    crossed: bool = Field(
        True,
        description="Also fit one model across all dependent variables, with a random intercept per subject and "
        "per dependent variable (Laplace); the per-variable models use 10-node adaptive Gauss-Hermite quadrature.",
    )


class BayesTest(StrictModel):
    """JZS Bayes factors of the ANOVA's effects, each as a t test (beyond the paper)."""

    r: Annotated[float, Field(gt=0)] = Field(
        math.sqrt(2) / 2,
        description="Scale of the Cauchy prior on the effect size: sqrt(2)/2 = 0.7071, BayesFactor's 'medium' "
        "(pingouin's 0.707 rounds it, which moves BF10 by about 1e-4).",
    )


class AssumptionsTest(StrictModel):
    """Normality of the ANOVA's residuals and homogeneity across the groups, reported, no gatekeeping."""

    levene_center: Literal["mean", "median"] = Field(
        "mean", description="Levene's test centred on the group means (afex::test_levene) or medians (Brown-Forsythe)."
    )


class ApaOutput(StrictModel):
    """APA-style sentences and table of the ANOVA (beyond the paper)."""


class ExportsOutput(StrictModel):
    """Files for co-authors who work in R or SPSS (beyond the paper)."""

    r_script: bool = Field(True, description="Write analysis.R: the ANOVA with afex (and the CLMM with ordinal).")
    spss: bool = Field(True, description="Write the responses as SPSS .sav with labels, long and wide.")


class Tests(StrictModel):
    """The tests to run; leave one out (or set it to null) to skip it."""

    mixed_anova: MixedAnovaTest = Field(default_factory=MixedAnovaTest)
    nonparametric: NonparametricTest | None = None
    reliability: ReliabilityTest | None = None
    power: PowerTest | None = None
    effect_sizes: EffectSizesTest | None = None
    sphericity: SphericityTest = Field(default_factory=SphericityTest)
    pairwise: PairwiseTest | None = None
    art: ArtTest | None = None
    crossover: CrossoverTest | None = None
    clmm: ClmmTest | None = None
    bayes: BayesTest | None = None
    assumptions: AssumptionsTest | None = None


class Outputs(StrictModel):
    """Extra files the stage writes (beyond the paper)."""

    apa: ApaOutput | None = None
    exports: ExportsOutput | None = None


class AnalysisPlan(StrictModel):
    """A declared analysis plan (see ``analysis/paper.yaml``)."""

    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    subject: str = Field("respondent", description="Column of the response table naming the subject.")
    factors: Factors
    dependent_variables: DependentVariables = Field(default_factory=DependentVariables)
    alpha: Probability = Field(0.05, description="Significance level; p below it is shown in bold.")
    tests: Tests = Field(default_factory=Tests)
    corrections: list[CorrectionMethod] = Field(
        default_factory=list,
        description="Multiple-comparison corrections of the ANOVA p-values across the dependent "
        "variables, each effect a family of its own (beyond the paper).",
    )
    outputs: Outputs = Field(default_factory=Outputs, description="APA text and table, R and SPSS exports.")
    exclusions: list[Literal["attention_failed", "too_fast", "straightlined"]] = Field(
        default_factory=list,
        description="Flags of the survey stage's quality.csv whose respondents are left out before the "
        "analysis (study.analysis.exclusions); the report's respondent flow counts them. The paper excluded none.",
    )
    apriori: AprioriPower | None = Field(
        None,
        description="A-priori power and sample size of every effect, from expected means or a smallest effect "
        "of interest per statement (study.analysis.apriori; `study power`; beyond the paper).",
    )

    @model_validator(mode="after")
    def _columns_distinct(self) -> AnalysisPlan:
        columns = [
            self.subject,
            self.factors.within.name,
            self.factors.between.name,
            self.dependent_variables.column,
            self.dependent_variables.by,
        ]
        if len(set(columns)) != len(columns):
            raise ValueError("subject, the factors, dependent_variables.column and .by must name different columns")
        if len(self.factors.within.levels) > 2:
            two_level = [name for name in ("nonparametric", "power", "crossover") if getattr(self.tests, name)]
            if two_level:
                raise ValueError(
                    f"tests.{two_level[0]} needs a within factor with 2 levels, "
                    f"{self.factors.within.name} has {len(self.factors.within.levels)}"
                )
        if self.tests.reliability is not None and self.dependent_variables.include != "all":
            known = set(self.dependent_variables.include)
            for name, items in self.tests.reliability.subscales.items():
                unknown = [item for item in items if item not in known]
                if unknown:
                    raise ValueError(
                        f"tests.reliability.subscales.{name}: {', '.join(unknown)} not in dependent_variables.include"
                    )
        return self


def load_plan(path: str | Path) -> AnalysisPlan:
    """Read and validate an analysis plan.

    Parameters
    ----------
    path : str or Path
        A YAML analysis plan.

    Returns
    -------
    AnalysisPlan

    Raises
    ------
    ProtocolError
        One line ``file:line: key: what was expected`` for a missing file,
        malformed YAML, an unknown key or an impossible value.

    Examples
    --------
    >>> from study.analysis import PAPER_PLAN   # analysis/paper.yaml
    >>> plan = load_plan(PAPER_PLAN)
    >>> plan.factors.within.name, plan.factors.between.name, plan.tests.mixed_anova.ss_type
    ('model', 'knowledge', 3)
    """
    return load_yaml_model(path, AnalysisPlan)


def two_by_two(
    within: tuple[str, ...] = ("a", "b"), between: tuple[str, ...] = ("n", "e"), **sections: object
) -> AnalysisPlan:
    """A plan of the paper's design for examples: Model within, Knowledge between, each level its own label.

    ``sections`` are further keys of the plan (``apriori={...}``).

    Examples
    --------
    >>> plan = two_by_two(between=("novice", "expert"))
    >>> plan.factors.within.name, list(plan.factors.within.levels), list(plan.factors.between.levels)
    ('model', ['a', 'b'], ['novice', 'expert'])
    """
    factors = {
        "within": {"name": "model", "levels": {level: level for level in within}},
        "between": {"name": "knowledge", "levels": {level: level for level in between}},
    }
    return AnalysisPlan.model_validate({"name": "example", "factors": factors, **sections})
