"""The files the analysis stage publishes, and their loaders.

Every table is a CSV named after it (:func:`table_file`): ``anova``, ``cells``,
``table2`` and ``diagnostics`` always, the others where the analysis plan asks for them.
``analysis.json`` says what was run and which tables hold it; :func:`load_meta`
reads it back as the record the stage wrote (:class:`study.analysis.meta.AnalysisMeta`).
The report and ``study report``'s comparison page read them through
:func:`load_meta` and :func:`load_table`.

``study power`` writes ``runs/<name>/power/`` (:data:`POWER_DIR`), outside any
stage: :data:`POWER_TABLES`, ``power.json`` (:func:`load_power_settings`) and,
with ``--gaze``, ``gaze_power.json`` (:func:`load_gaze_power`); the report reads
them through these loaders.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from pydantic import TypeAdapter

from study._records import load_json_record
from study.analysis.meta import AnalysisMeta
from study.analysis.plan import CORRECTION_METHODS
from study.analysis.power_meta import GazePowerSettings, PowerRecord
from study.context import Published
from study.errors import DataError, missing_from_stage

__all__ = [
    "ANALYSIS_JSON",
    "APA_TXT",
    "PUBLISHES",
    "QQ_SVG",
    "R_SCRIPT",
    "SAV_LONG",
    "SAV_WIDE",
    "TABLE2_HTML",
    "APRIORI_FIGURE",
    "GAZE_FIGURE",
    "GAZE_POWER_JSON",
    "ORDINAL_POWER",
    "POWER_DIR",
    "POWER_SETTINGS",
    "POWER_TABLES",
    "TABLES",
    "GazePowerResult",
    "load_gaze_power",
    "load_meta",
    "load_power_settings",
    "load_power_table",
    "load_table",
    "table_file",
]

ANALYSIS_JSON = "analysis.json"
TABLE2_HTML = "table2.html"
APA_TXT = "apa.txt"
QQ_SVG = "qq.svg"
R_SCRIPT = "analysis.R"
SAV_LONG = "responses_long.sav"
SAV_WIDE = "responses_wide.sav"

TABLES: dict[str, str] = {
    "anova": "the two-way mixed ANOVA per dependent variable (study.analysis.ANOVA_COLUMNS)",
    "cells": "mean, SD and n per dependent variable x within level x between level",
    "table2": "the paper's Table 2 layout: mean (SD) per cell and the three p-values",
    **{
        method: f"the ANOVA p-values corrected by {method} across the dependent variables, per effect"
        for method in CORRECTION_METHODS
    },
    "nonparametric": "Wilcoxon signed-rank (within) and Mann-Whitney U (between) per dependent variable",
    "subscale_scores": "each subject's subscale scores",
    "subscale_cells": "mean, SD and n of the subscale scores per cell",
    "subscale_anova": "the mixed ANOVA of the subscale scores",
    "reliability": "Cronbach's alpha of each subscale per within level, with its CI",
    "power": "simulated power per sample size, dependent variable and effect",
    "power_summary": "the smallest sample size reaching the target power",
    "sphericity": "Mauchly's test, Greenhouse-Geisser and Huynh-Feldt epsilons and corrected p (k > 2 within levels)",
    "effect_sizes": "partial eta squared with its noncentral-F interval and generalized eta squared per effect",
    "pairwise": "pairwise comparisons of the within levels with Holm's correction (emmeans pairs)",
    "art": "the aligned rank transform ANOVA per dependent variable, with ARTool's alignment checks",
    "crossover": "the AB/BA crossover's sequence (carryover), period and treatment effects (Jones & Kenward)",
    "clmm_coefficients": "the cumulative link mixed models' thresholds and coefficients with SEs (ordinal::clmm)",
    "clmm_lr_tests": "likelihood-ratio tests of each effect in the cumulative link mixed models",
    "clmm_nominal": "the proportional-odds check: nominal-effects LR tests (ordinal::nominal_test)",
    "clmm_fits": "every cumulative link mixed model fitted: method, log-likelihood, random-intercept SDs",
    "clmm_anova": "the CLMM's LR p beside the ANOVA's p for every dependent variable and effect",
    "bayes": "JZS Bayes factors BF10 of each effect as a t test (BayesFactor's ttestBF)",
    "assumptions": "Shapiro-Wilk on the ANOVA residuals and Levene across the groups per within level",
    "residuals": "each score's residual from its cell mean (the Q-Q plot's data)",
    "diagnostics": "what each analysis could not estimate per dependent variable and effect, and why "
    "(study.analysis.diagnostics.DIAGNOSTIC_COLUMNS)",
    "apa": "the APA table of the ANOVA: formatted F, df, p, partial eta squared with its CI, generalized eta squared",
}
"""Every table the stage can write, by name (its file is :func:`table_file`)."""

ALWAYS = ("anova", "cells", "table2", "diagnostics")
"""The tables every plan produces; the others exist only where the plan asks for them."""


def table_file(name: str) -> str:
    """The file name of table ``name`` in the analysis stage folder.

    Examples
    --------
    >>> table_file("holm")
    'holm.csv'
    """
    if name not in TABLES:
        raise ValueError(f"{name!r} is not a table of the analysis stage (tables: {', '.join(TABLES)})")
    return f"{name}.csv"


PUBLISHES = (
    *(Published(table_file(name), description, optional=name not in ALWAYS) for name, description in TABLES.items()),
    Published(TABLE2_HTML, "Table 2 as an HTML table (p < alpha in bold)"),
    Published(APA_TXT, "the APA table as plain text and a sentence per dependent variable", optional=True),
    Published(QQ_SVG, "normal Q-Q plots of the ANOVA residuals, one panel per dependent variable", optional=True),
    Published(
        R_SCRIPT, "an R script reproducing the ANOVA (afex) and the CLMM (ordinal) from responses.csv", optional=True
    ),
    Published(SAV_LONG, "the responses as SPSS .sav with variable and value labels, one row per rating", optional=True),
    Published(SAV_WIDE, "the responses as SPSS .sav, one row per respondent", optional=True),
    Published(
        ANALYSIS_JSON,
        "what was run: the plan, the sums-of-squares type, subjects per group, the response "
        "source, the tables written, the power settings",
    ),
)


def load_meta(folder: Path) -> AnalysisMeta:
    """``analysis.json`` of an analysis stage folder, read back as the record the stage wrote.

    Raises
    ------
    DataError
        If the file is missing, is not JSON or does not hold an :class:`~study.analysis.meta.AnalysisMeta`:
        ``<file>: <first bad key>: <what was expected>`` and how to write it again.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / ANALYSIS_JSON).write_text("[1, 2]")
    >>> load_meta(folder)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    study.errors.DataError: .../analysis.json: must be a mapping of keys; the analysis stage writes it: rerun it ...
    """
    return load_json_record(Path(folder) / ANALYSIS_JSON, _META, _REWRITE)


_REWRITE = "the analysis stage writes it: rerun it (study run PROTOCOL --force analysis)"

_META = TypeAdapter(AnalysisMeta)
"""Validates ``analysis.json`` as the record, nested records included; strict: no ``"3"`` for 3."""


def load_table(folder: Path, name: str, text_columns: Iterable[str] = ()) -> pd.DataFrame:
    """Table ``name`` (one of :data:`TABLES`) of an analysis stage folder.

    Parameters
    ----------
    folder : Path
        The analysis stage's folder.
    name : str
        The table (``anova``, ``cells``, ``table2``, a correction method, ...).
    text_columns : iterable of str
        Columns read as text whatever they hold (the plan's dependent-variable
        column: statements named ``1``, ``2`` stay names).

    Raises
    ------
    DataError
        If the file is missing (the plan did not ask for it, or the folder is
        damaged) or is not a readable CSV.
    """
    return _read_csv(Path(folder) / table_file(name), text_columns)


def _read_csv(path: Path, text_columns: Iterable[str] = ()) -> pd.DataFrame:
    """A CSV table; a missing or unreadable file is a DataError naming it."""
    try:
        return pd.read_csv(path, dtype={column: str for column in text_columns})
    except FileNotFoundError:
        raise missing_from_stage(path) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: not a readable CSV: {str(error).splitlines()[0]}") from None


POWER_DIR = "power"
"""The folder of ``runs/<name>/`` that ``study power`` writes."""
POWER_SETTINGS = "power.json"
GAZE_POWER_JSON = "gaze_power.json"
APRIORI_FIGURE = "apriori_curves.svg"
GAZE_FIGURE = "gaze_power.svg"
ORDINAL_POWER = "ordinal_power"
"""The CLMM's simulated power, the table ``study power`` writes as ``ordinal_power.csv`` (``apriori.ordinal``)."""
POWER_PUBLISHES = (
    Published(
        "apriori.csv",
        "per statement and effect: f, the N for the target power, the planned N's power, the detectable f",
    ),
    Published("apriori_curves.csv", "power against total respondents per statement and effect"),
    Published(APRIORI_FIGURE, "the curves as a figure"),
    Published(f"{ORDINAL_POWER}.csv", "the CLMM's and the ART's simulated power per size and effect", optional=True),
    Published("pilot.csv", "with --pilot: the pilot's cell means, n, SD and correlation per statement", optional=True),
    Published(
        "gaze_power.csv",
        "with --gaze: per model pair, dataset and participant count, the means, fold SDs, paired SD and detectable "
        "difference (study.analysis.fold_power.PAIR_COLUMNS)",
        optional=True,
    ),
    Published("gaze_power_folds.csv", "with --gaze: every simulated fold's test top-1", optional=True),
    Published(GAZE_FIGURE, "with --gaze: the detectable difference against participants", optional=True),
    Published("gaze_power_needed.csv", "with --gaze: the participants the declared difference needs", optional=True),
    Published(GAZE_POWER_JSON, "with --gaze: the models, grid, replications, difference, test and seed", optional=True),
    Published(POWER_SETTINGS, "the inputs and their SHA-256, the settings, the seconds taken, every output's SHA-256"),
)
"""Every file of ``runs/<name>/power/``, as a stage declares its folder (``study power`` is no stage)."""
POWER_TABLES = tuple(p.pattern.removesuffix(".csv") for p in POWER_PUBLISHES if p.pattern.endswith(".csv"))
"""The tables of the power folder by name (:func:`load_power_table`)."""


def load_power_settings(folder: Path) -> PowerRecord:
    """``power.json`` of a ``study power`` folder, read back as the record ``study power`` wrote.

    It names the protocol, the analysis plan and its SHA-256, the statements, the planned respondents,
    alpha and the corrections, the plan's ``apriori`` section as used, the pilot (or None), the seconds
    taken and every output's SHA-256 (:class:`~study.analysis.power_meta.PowerRecord`).

    Raises
    ------
    DataError
        If the file is missing, is not JSON or does not hold the record: one line naming the file, the
        first bad key and how to write it again.
    """
    return load_json_record(Path(folder) / POWER_SETTINGS, _POWER, _REWRITE_POWER)


_POWER = TypeAdapter(PowerRecord)
_GAZE_POWER = TypeAdapter(GazePowerSettings)
_REWRITE_POWER = "study power writes it: rerun it (study power PROTOCOL)"
_REWRITE_GAZE = "study power --gaze writes it: rerun it (study power PROTOCOL --gaze)"


def load_power_table(folder: Path, name: str, text_columns: Iterable[str] = ()) -> pd.DataFrame:
    """Table ``name`` (one of :data:`POWER_TABLES`) of a ``study power`` folder.

    Raises
    ------
    DataError
        If the file is missing or is not a readable CSV.
    """
    if name not in POWER_TABLES:
        raise ValueError(f"{name!r} is not a table of study power (tables: {', '.join(POWER_TABLES)})")
    return _read_csv(Path(folder) / f"{name}.csv", text_columns)


@dataclass(frozen=True)
class GazePowerResult:
    """What ``study power --gaze`` found: the pair table, the participants needed and how they were computed.

    Attributes
    ----------
    summary : DataFrame
        ``gaze_power.csv`` (:data:`study.analysis.fold_power.PAIR_COLUMNS`).
    needed : DataFrame
        ``gaze_power_needed.csv``: experiment, window, model_a, model_b, n_required (NaN: beyond the grid).
    settings : GazePowerSettings
        ``gaze_power.json``: the models, whether networks were trained, the grid, the replications, the
        declared difference, the target power, alpha, the test, the seed and the seconds taken.
    """

    summary: pd.DataFrame
    needed: pd.DataFrame
    settings: GazePowerSettings

    @property
    def networks(self) -> bool:
        """Whether the networks were trained (else the figures are the baselines' and the oracle's)."""
        return self.settings.networks


def load_gaze_power(folder: Path) -> GazePowerResult | None:
    """The gaze models' power in a ``study power`` folder; None where ``--gaze`` did not run.

    Raises
    ------
    DataError
        If ``gaze_power.json`` is there but is not the record, or a table it names is missing or broken.
    """
    path = Path(folder) / GAZE_POWER_JSON
    if not path.is_file():
        return None
    settings = load_json_record(path, _GAZE_POWER, _REWRITE_GAZE)
    return GazePowerResult(
        load_power_table(folder, "gaze_power"), load_power_table(folder, "gaze_power_needed"), settings
    )
