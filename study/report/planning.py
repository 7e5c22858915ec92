"""The report's sections on the study's planning: the a-priori power analysis, the deviations from the preregistration.

The a-priori table is computed from the report's own slice (the analysis plan,
the questionnaire and the planned respondents), the same numbers ``study
power`` prints. What ``study power`` alone computes (a pilot's effects,
``--pilot``; the gaze models' power, ``--gaze``) is read from the
``runs/<name>/power/`` folder the slice names (``ReportConfig.power``, hashed by
content: the report reruns after each ``study power``).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from study._manifest import hash_file
from study.analysis.apriori import apriori_power, curve_figure
from study.analysis.files import (
    APRIORI_FIGURE,
    GAZE_FIGURE,
    ORDINAL_POWER,
    load_gaze_power,
    load_meta,
    load_power_settings,
    load_power_table,
)
from study.analysis.fold_power import gaze_figure
from study.analysis.plan import AnalysisPlan
from study.report.config import ReportConfig
from study.report.deviations import deviations, load_registration, registration_of, report_settings
from study.report.sections import Section, read
from study.report.tables import TableWriter, number
from study.survey.plan import load_survey

APRIORI_CAPTION = (
    "Power against total respondents per effect (dashed: the target power; dotted: the planned respondents); "
    "statements with the same assumption share a line."
)
GAZE_CAPTION = (
    "The smallest difference in test top-1 the corrected t-test detects with the target power, against simulated "
    "participants per experiment (bars: Monte Carlo error; dashed: the declared difference)."
)


def _plot(section: Section, assets: Path, name: str, caption: str) -> Path:
    """Where a figure of the section goes (``assets/plots/<name>``, its folder made), listed with its caption."""
    target = assets / "plots" / name
    target.parent.mkdir(parents=True, exist_ok=True)
    section.figures.append({"src": f"assets/plots/{name}", "caption": caption})
    return target


def _items(config: ReportConfig, plan: AnalysisPlan) -> list[str]:
    include = plan.dependent_variables.include
    return list(include) if include != "all" else load_survey(config.survey).item_ids


def apriori_section(config: ReportConfig, plan: AnalysisPlan, tables: TableWriter, assets: Path) -> Section | None:
    """The a-priori power of every planned test (the plan's ``apriori`` section); None where it has none.

    Where ``study power --pilot RUN`` ran, the pilot's effects and the respondents they need follow the
    plan's table, which stays the plan's (a smallest effect of interest), as the section says.
    """
    if plan.apriori is None:
        return None
    counts = config.survey.respondents.counts()
    planned = {level: counts.get(level, 0) for level in plan.factors.between.levels}
    result = apriori_power(plan, _items(config, plan), planned)
    section = Section(
        "apriori",
        "A-priori power and sample size",
        "generated",
        "Computed from the analysis plan and the planned respondents, before any data (`study power`).",
    )
    table = result.table
    if table.empty:
        section.absent.append("No statement has an a-priori assumption in the plan's apriori.statements.")
        return section
    first = table.iloc[0]
    section.paragraphs.append(
        f"Noncentral F, as G*Power's repeated-measures family (Faul et al. 2007): power {first['target']:g} "
        f"sought per test at alpha {first['alpha']:.4g} per test"
        + (
            f" (alpha {plan.alpha:g} / {len(_items(config, plan))} statements, the strictest step of "
            f"{plan.corrections[0]})"
            if first["alpha"] < plan.alpha
            else ""
        )
        + f"; {int(first['n_planned'])} respondents planned "
        f"({', '.join(f'{n} {level}' for level, n in planned.items())})."
    )
    by = plan.dependent_variables.by
    shown = table[[by, "source", "f", "pes", "correlation", "n_required", "power_planned", "f_detectable"]]
    section.tables.append(
        tables.add(
            "apriori",
            table,
            f"Per {by} and effect: the assumed Cohen's f (and partial η²), the total respondents needed for the "
            "target power in the planned group ratio, the planned respondents' power, and the smallest f they "
            "detect with the target power (sensitivity).",
            shown=shown,
            formats={
                "f": number(3),
                "pes": number(3),
                "correlation": number(2),
                "n_required": _whole,
                "power_planned": number(3),
                "f_detectable": number(3),
            },
            headers={
                "pes": "partial η²",
                "correlation": "ρ",
                "n_required": "N for target power",
                "power_planned": "power at planned N",
                "f_detectable": "detectable f",
            },
        )
    )
    curve_figure(result, plan, _plot(section, assets, APRIORI_FIGURE, APRIORI_CAPTION))
    if config.power is not None:
        _add_pilot(section, config.power.parent, plan, Path(config.analysis.plan), table, tables)
        _add_ordinal(section, config.power.parent, tables)
    return section


def _add_ordinal(section: Section, folder: Path, tables: TableWriter) -> None:
    """The CLMM's and ART's simulated power, where the last ``study power`` simulated it (``apriori.ordinal``)."""
    settings = read(load_power_settings, folder)
    if f"{ORDINAL_POWER}.csv" not in settings.outputs:
        return
    ordinal = read(load_power_table, folder, ORDINAL_POWER, ["method", "effect"])
    jobs = settings.ordinal_jobs
    engine = "an unrecorded" if jobs is None else jobs.engine.get("kind", "an unrecorded")
    section.paragraphs.append(
        f"The ratings as ordinal (`study power`, the plan's apriori.ordinal): {int(ordinal['simulations'].max())} "
        "studies simulated per size from the declared thresholds, random-intercept SD and log-odds, each fitted "
        "with the cumulative link mixed model (likelihood-ratio tests) and the aligned rank transform ANOVA at the "
        f"plan's alpha; the Monte Carlo error of a power p from S studies is sqrt(p (1 - p) / S). They ran as "
        f"{0 if jobs is None else jobs.jobs} jobs on the {engine} engine, seeded per study, so the table is the same "
        "on any engine."
    )
    section.tables.append(
        tables.add(
            "apriori_ordinal",
            ordinal,
            "Per method, effect and total respondents: the declared log-odds, the simulated power with its Monte "
            "Carlo error, the studies and those whose fit gave no p (counted as not significant).",
            formats={"log_odds": number(2), "power": number(3), "mc_error": number(3)},
            headers={"n_total": "N", "log_odds": "log-odds", "mc_error": "MC error", "simulations": "studies"},
        )
    )


def _add_pilot(
    section: Section, folder: Path, plan: AnalysisPlan, plan_path: Path, table: pd.DataFrame, tables: TableWriter
) -> None:
    """The pilot's effects beside the plan's, where the last ``study power`` took them from a pilot run."""
    settings = read(load_power_settings, folder)
    pilot = settings.pilot
    if pilot is None:
        return
    by = plan.dependent_variables.by
    piloted = read(load_power_table, folder, "apriori", [by])
    estimates = read(load_power_table, folder, "pilot", [by])
    keys = [by, "effect"]
    columns = ["f", "n_required", "power_planned"]
    both = table[[*keys, *columns]].merge(piloted[[*keys, *columns]], on=keys, suffixes=("_plan", "_pilot"))
    stale = settings.plan_sha256 != hash_file(plan_path)
    section.paragraphs.append(
        f"A pilot: `study power --pilot {pilot.run}` estimated every {by}'s cell means, SD and correlation from "
        f"{pilot.responses} (sha256:{pilot.sha256[:12]}); the second table gives the effects they "
        "imply and the respondents those need, beside the plan's. The first table, and the sample size, use the "
        "plan's assumptions, not the pilot's: a pilot's effects are noisy and, once pilots that show nothing are "
        "dropped, biased upwards (Albers & Lakens 2018)."
        + (" The pilot was powered under another version of the analysis plan." if stale else "")
    )
    whole = {f"n_required_{side}": _whole for side in ("plan", "pilot")}
    section.tables.append(
        tables.add(
            "apriori_pilot",
            both,
            f"Per {by} and effect: Cohen's f, the respondents needed for the target power and the planned "
            "respondents' power, from the plan's assumptions and from the pilot's estimates.",
            formats={
                **{f"{c}_{side}": number(3) for c in ("f", "power_planned") for side in ("plan", "pilot")},
                **whole,
            },
            headers={
                "f_plan": "f (plan)",
                "n_required_plan": "N (plan)",
                "power_planned_plan": "power at planned N (plan)",
                "f_pilot": "f (pilot)",
                "n_required_pilot": "N (pilot)",
                "power_planned_pilot": "power at planned N (pilot)",
            },
        )
    )
    section.tables.append(
        tables.add(
            "pilot_estimates",
            estimates,
            f"The pilot's estimates per {by} and cell: mean rating, respondents, the pooled SD of one rating and the "
            "pooled correlation between a respondent's ratings (G*Power's inputs).",
            formats={"mean": number(2), "sd": number(3), "correlation": number(3)},
        )
    )


def gaze_power_section(config: ReportConfig, tables: TableWriter, assets: Path) -> Section | None:
    """The gaze models' comparison over folds by simulated participants (``study power --gaze``); None without it."""
    if config.power is None:
        return None
    found = read(load_gaze_power, config.power.parent)
    if found is None:
        return None
    settings = found.settings
    section = Section(
        "gaze_power",
        "Gaze models: participants for a comparison over folds",
        "simulated",
        "From participants simulated with the protocol's own simulator (`study power --gaze`), before any recording.",
    )
    section.paragraphs.append(
        f"For {', '.join(str(n) for n in settings.participants)} simulated participants per experiment, "
        f"{settings.replications} seeded groups each, the models were evaluated on the run's "
        f"{settings.folds} situation-grouped folds; {settings.note}. The SDs are across the folds of one "
        "group, averaged over the groups, with their Monte Carlo errors (SD over the groups / sqrt(groups)). "
        f"The detectable difference is the smallest mean difference in test top-1 found with power "
        f"{settings.target:g} at alpha {settings.alpha:g} by the {settings.test}."
    )
    summary = found.summary
    shown = summary[
        [
            "experiment",
            "window",
            "model_a",
            "model_b",
            "n_participants",
            "mean_a",
            "mean_b",
            "sd_a",
            "sd_b",
            "sd_diff",
            "sd_diff_mc",
            "detectable_difference",
            "detectable_difference_mc",
        ]
    ]
    section.tables.append(
        tables.add(
            "gaze_power",
            summary,
            "Per dataset, model pair and simulated participants per experiment: mean test top-1 and its fold SD "
            "for each model, the SD of their paired fold difference (a - b) and the smallest difference detectable.",
            shown=shown,
            formats={c: number(3) for c in shown.columns if c not in ("experiment", "window", "model_a", "model_b")}
            | {"n_participants": number(0)},
            headers={
                "n_participants": "N",
                "sd_a": "fold SD a",
                "sd_b": "fold SD b",
                "sd_diff": "SD of a - b",
                "sd_diff_mc": "± MC",
                "detectable_difference": "detectable difference",
                "detectable_difference_mc": "± MC",
            },
        )
    )
    gaze_figure(summary, settings.difference, _plot(section, assets, GAZE_FIGURE, GAZE_CAPTION))
    largest = max(settings.participants)
    section.tables.append(
        tables.add(
            "gaze_power_needed",
            found.needed,
            f"Simulated participants per experiment for the declared difference of {settings.difference:g} "
            f"in test top-1 (blank: more than {largest}, beyond the simulated grid).",
            formats={"n_required": _whole_or_blank},
            headers={"n_required": "participants needed"},
        )
    )
    return section


def _whole_or_blank(value: object) -> str:
    return "" if pd.isna(value) else str(int(float(str(value))))


def _whole(value: object) -> str:
    return "beyond the search" if pd.isna(value) else str(int(float(str(value))))


_KIND_TEXT = {"setting": "setting changed", "sample": "respondents", "exclusion": "exclusion rule", "test": "test"}


def deviations_section(config: ReportConfig, plan: AnalysisPlan, analysis: Path, tables: TableWriter) -> Section | None:
    """ "Deviations from the preregistration": every difference from the registration the protocol names.

    None where the protocol names none. The run's settings are compared key by
    key with the registered ones (:func:`study.report.deviations.deviations`),
    the respondents with responses per group with the planned, the exclusion
    rules and tests with the declared; an empty list is said in words.
    """
    if config.preregistration is None and config.preregistration_sha256 is None:
        return None
    section = Section(
        "deviations",
        "Deviations from the preregistration",
        "generated",
        "What ran, compared with what was registered (`study prereg`; the protocol's preregistration key).",
    )
    counts = config.survey.respondents.counts()
    planned = {level: counts.get(level, 0) for level in plan.factors.between.levels}
    files = {"questionnaire": Path(config.survey.questionnaire), "plan": Path(config.analysis.plan)}
    current = registration_of(report_settings(config), files, plan, planned, config.study.name)
    if config.preregistration is None:
        registered_hash = str(config.preregistration_sha256)
        same = registered_hash == current.sha256
        section.paragraphs.append(
            f"Registered only by the hash of its settings, sha256:{registered_hash}: this run's settings "
            + (
                "have that hash: no setting deviates."
                if same
                else f"hash to sha256:{current.sha256}, so at least one "
                "setting deviates; name the prereg.json itself (preregistration: FILE) to list the differences."
            )
            + " Respondents, exclusions and tests are compared only with the file."
        )
        return section
    registered = load_registration(config.preregistration)
    flow = read(load_meta, analysis).respondent_flow
    excluded = {rule: count.total for rule, count in flow.excluded.items()}
    found = deviations(registered, current, flow.completed.by_group, excluded)
    section.paragraphs.append(f"Registered under {config.preregistration.name} (settings sha256:{registered.sha256}).")
    if not found:
        section.paragraphs.append(
            "No deviations: every setting, the respondents per group, the exclusion rules and the tests are as "
            "registered."
        )
        return section
    frame = pd.DataFrame(
        [{"kind": _KIND_TEXT[d.kind], "key": d.key, "registered": d.registered, "ran": d.ran} for d in found]
    )
    section.paragraphs.append(f"{len(found)} deviations from the preregistration.")
    section.tables.append(
        tables.add(
            "deviations",
            frame,
            "Every difference between the preregistration and this run: settings (the analysis plan's under plan.; a "
            "file by its SHA-256), respondents recruited against planned, exclusion rules and tests.",
        )
    )
    return section
