"""The statistics of the questionnaire (paper section 4.4, Table 2), and the extras a reviewer asks for.

Stage function :func:`run` reads the survey stage's long response table, runs
the analysis plan the protocol names and writes its tables as CSV
(:mod:`study.analysis.files` declares them and loads them back):

``anova.csv``
    The two-way mixed ANOVA per statement (:data:`ANOVA_COLUMNS`).
``cells.csv``
    Mean, SD and n per statement x within level x between level.
``table2.csv``, ``table2.html``
    The paper's Table 2 layout.
``<method>.csv`` (``holm.csv``)
    Each correction the plan names, across the statements, per effect.
``nonparametric.csv``
    Wilcoxon signed-rank (within) and Mann-Whitney U (between) per statement.
``subscale_scores.csv``, ``subscale_cells.csv``, ``subscale_anova.csv``, ``reliability.csv``
    Subscale scores, their cell means, their ANOVA, and Cronbach's alpha with its CI.
``power.csv``, ``power_summary.csv``
    Simulated power per sample size, and the sample size reaching the target.
``analysis.json``
    What was run: the plan, the sums-of-squares type, the subjects per group,
    whether the responses were simulated or recorded, and which files hold what
    (:class:`AnalysisMeta`, read back by :func:`load_meta`).
"""

from study._lazy import lazy_exports

# Public names and where they live; imported on first use so that loading a
# protocol (which imports study.analysis.config) does not import pingouin.
_EXPORTS = {
    "PUBLISHES": "study.analysis.files",
    "ANOVA_COLUMNS": "study.analysis.anova",
    "AnalysisConfig": "study.analysis.config",
    "AnalysisMeta": "study.analysis.meta",
    "AnalysisPlan": "study.analysis.plan",
    "PAPER_PLAN": "study.analysis.config",
    "SimulatedScores": "study.analysis.power",
    "analyse": "study.analysis._analyse",
    "anova_arrays": "study.analysis.anova",
    "anova_by": "study.analysis.tables",
    "bootstrap_simulator": "study.analysis.simulator",
    "complete_cases": "study.analysis.responses",
    "correct_pvalues": "study.analysis.extras",
    "dependent_variable_order": "study.analysis.responses",
    "describe_cells": "study.analysis.tables",
    "format_p": "study.analysis.tables",
    "load_meta": "study.analysis.files",
    "load_plan": "study.analysis.plan",
    "load_table": "study.analysis.files",
    "mixed_anova": "study.analysis.anova",
    "natural_key": "study.analysis.responses",
    "nonparametric_tests": "study.analysis.extras",
    "read_responses": "study.analysis.responses",
    "reliability": "study.analysis.extras",
    "required_sizes": "study.analysis.power",
    "respondent_share": "study.analysis.simulator",
    "responses_to_arrays": "study.analysis.power",
    "simulate_power": "study.analysis.power",
    "split_sizes": "study.analysis.power",
    "subscale_scores": "study.analysis.extras",
    "survey_simulator": "study.analysis.simulator",
    "table2": "study.analysis.tables",
    "table_file": "study.analysis.files",
    "table2_html": "study.analysis.tables",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
