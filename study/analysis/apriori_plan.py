"""The analysis plan's ``apriori`` section: what a-priori power and sample size are computed from.

Declared before any data come in, per statement: either the cell means a lab
expects (on the rating scale, with the SD of one rating and the correlation
between a respondent's repeated ratings), or a smallest effect size of interest
(Cohen's f, or partial eta squared), for each effect of the mixed ANOVA. The
key ``default`` holds what every statement not named gets.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, TypeVar

from pydantic import AfterValidator, Field, field_validator, model_validator

from study._config import StrictModel
from study.analysis.effects import Effect

Number = TypeVar("Number", int, float)

Correlation = Annotated[float, Field(gt=-1, lt=1)]
PositiveSize = Annotated[float, Field(gt=0, le=10)]
Share = Annotated[float, Field(gt=0, lt=1)]


def _increasing(value: list[Number]) -> list[Number]:
    if sorted(set(value)) != value:
        raise ValueError("must be strictly increasing")
    return value


Increasing = AfterValidator(_increasing)
"""A list's check that its values strictly increase (thresholds, sample sizes)."""


class Assumption(StrictModel):
    """What one statement's power is computed from: expected means, or a smallest effect of interest.

    Exactly one of ``means``, ``f`` and ``pes``. ``f`` and ``pes`` are either one
    number for every effect or a mapping effect -> number (an effect left out
    is not analysed). ``pes`` is partial eta squared as G*Power defines it for
    repeated measures ("as in G*Power", from the SD of one rating, f^2 =
    pes / (1 - pes)), not SPSS's, whose within effects already hold the
    correlation (G*Power's Options button, "as in SPSS", which folds the correlation into f, as
    Superpower's vignette shows it).
    """

    means: dict[str, dict[str, float]] | None = Field(
        None,
        description="Expected mean rating per within level, then per between level "
        "(`{screen: {novice: 3.4, expert: 3.9}, vr: {...}}`); needs `sd`.",
    )
    sd: Annotated[float, Field(gt=0)] | None = Field(None, description="SD of one rating in every cell (with `means`).")
    f: PositiveSize | dict[Effect, PositiveSize] | None = Field(
        None, description="Cohen's f of the smallest effect of interest, for every effect or per effect."
    )
    pes: Share | dict[Effect, Share] | None = Field(
        None, description="Partial eta squared of the smallest effect of interest (G*Power's), instead of f."
    )
    correlation: Correlation = Field(
        0.5,
        description="Correlation between a respondent's ratings under the within levels (G*Power's 'corr among "
        "rep measures'; 0.5 is its default, not a value from the paper, which reports none).",
    )
    epsilon: Annotated[float, Field(gt=0, le=1)] = Field(
        1.0,
        description="Nonsphericity correction epsilon of the within effects (k > 2 within levels; at least "
        "1/(k-1)); 1 assumes sphericity, as G*Power's default.",
    )

    @field_validator("means", mode="before")
    @classmethod
    def _levels_as_text(cls, value: object) -> object:
        if isinstance(value, dict):
            return {str(k): ({str(g): m for g, m in v.items()} if isinstance(v, dict) else v) for k, v in value.items()}
        return value

    @model_validator(mode="after")
    def _one_source(self) -> Assumption:
        given = [name for name in ("means", "f", "pes") if getattr(self, name) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of means (with sd), f or pes" + (f", got {' and '.join(given)}" if given else "")
            )
        if (self.means is None) != (self.sd is None):
            raise ValueError("means and sd go together")
        return self

    def effect_f(self, effect: Effect) -> float | None:
        """Cohen's f of one effect from ``f`` or ``pes`` (None: not declared, or declared through means).

        Examples
        --------
        >>> round(Assumption(pes=0.06).effect_f("within"), 4)
        0.2526
        >>> Assumption(f={"between": 0.3}).effect_f("within") is None
        True
        """
        for value, convert in ((self.f, lambda f: f), (self.pes, lambda p: math.sqrt(p / (1 - p)))):
            if value is None:
                continue
            if isinstance(value, dict):
                return convert(value[effect]) if effect in value else None
            return convert(value)
        return None


def _log_odds(within: float, between: float, interaction: float) -> dict[Effect, float]:
    return {"within": within, "between": between, "interaction": interaction}


class OrdinalPower(StrictModel):
    """Power of the cumulative link mixed model by simulation (ordinal ratings, beyond G*Power)."""

    thresholds: Annotated[list[float], Field(min_length=1), Increasing] = Field(
        default_factory=lambda: [-2.0, -0.8, 0.4, 1.6],
        description="Cut points of the latent logistic scale between the answer values (4 for a 5-point "
        "scale), increasing; the default spreads a 5-point scale's answers unimodally around its middle.",
    )
    subject_sd: Annotated[float, Field(ge=0)] = Field(
        1.0, description="SD of the respondents' random intercepts on the latent (logit) scale."
    )
    log_odds: dict[Effect, float] = Field(
        default_factory=lambda: _log_odds(0.8, 0.8, 0.0),
        description="The fixed effects on the latent scale (logit): the second within level, the second "
        "between level and their product; an effect of 0 gives its false-positive rate.",
    )
    simulations: Annotated[int, Field(ge=2, le=100_000)] = Field(
        200, description="Simulated studies per sample size (200 gives power to about +-0.035 at 0.5)."
    )
    sizes: Annotated[list[Annotated[int, Field(ge=4)]], Field(min_length=1), Increasing] = Field(
        default_factory=lambda: [36, 72], description="Total respondents simulated, split in the planned ratio."
    )
    studies_per_job: Annotated[int, Field(ge=1, le=100_000)] = Field(
        20,
        description="Simulated studies per job of the engine (models.engine; study power --scheduler): how the "
        "work is cut, not what it gives (every study's draw is keyed by its index); 20 studies at two sizes are "
        "about 15 s of one core.",
        json_schema_extra={"hashed": False},
    )


class GazePower(StrictModel):
    """How the gaze models' fold-to-fold variation shrinks with participants (``study power --gaze``)."""

    participants: Annotated[list[Annotated[int, Field(ge=1, le=1000)]], Field(min_length=1), Increasing] = Field(
        default_factory=lambda: [4, 8, 15, 24],
        description="Simulated participants per experiment, increasing (15: the paper's; 24: beyond it).",
    )
    replications: Annotated[int, Field(ge=2, le=1000)] = Field(
        5, description="Seeded groups of simulated participants per count (the Monte Carlo errors come from them)."
    )
    difference: Annotated[float, Field(gt=0, lt=1)] = Field(
        0.05,
        description="The difference in mean test top-1 between two models a lab wants to detect: five "
        "accuracy points, a network that is better by a margin a reader notices (the paper's LSTM and "
        "Transformer differ by 0.6 points in VR, section 4.2, which no comparison over ten folds detects).",
    )


class AprioriPower(StrictModel):
    """The plan's ``apriori`` section: a-priori power and sample size of every effect of every statement."""

    target: Share = Field(0.8, description="The power sought (Cohen's 0.8 convention).")
    adjust: Literal["plan", "none"] = Field(
        "plan",
        description="`plan`: alpha is divided as the plan's first correction's strictest step across the "
        "statements (Holm, Bonferroni, FDR: alpha/m; Sidak and Holm-Sidak: 1-(1-alpha)^(1/m)), a lower bound "
        "of the corrected test's power for each statement; `none`: each statement at the plan's alpha.",
    )
    statements: dict[str, Assumption] = Field(
        description="Statement id (or `default`, for every statement not named) -> its assumptions."
    )
    largest_n: Annotated[int, Field(ge=4, le=100_000)] = Field(
        2000, description="The largest total sample searched; an effect needing more is reported as beyond it."
    )
    ordinal: OrdinalPower | None = Field(None, description="Also simulate the CLMM's power (slow; beyond G*Power).")
    gaze: GazePower = Field(
        default_factory=GazePower,
        description="The gaze models' comparison over folds by simulated participants (only with study power --gaze).",
    )

    @field_validator("statements", mode="before")
    @classmethod
    def _ids_as_text(cls, value: object) -> object:
        if isinstance(value, dict):
            return {str(k): v for k, v in value.items()}
        return value

    def assumption(self, item: str) -> Assumption | None:
        """What statement ``item`` is computed from: its own entry, else ``default`` (None: neither)."""
        return self.statements.get(item, self.statements.get("default"))
