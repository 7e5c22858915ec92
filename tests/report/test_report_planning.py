"""The report's planning: a pilot's effects beside the plan's, and the gaze models' power (study power)."""

from __future__ import annotations

import pandas as pd
import pytest

from study.analysis.files import POWER_PUBLISHES, load_gaze_power
from study.analysis.plan import load_plan
from study.cli import main
from study.protocol import load_protocol
from study.report.deviations import report_settings
from study.report.planning import apriori_section, gaze_power_section
from study.report.tables import TableWriter
from study.runner import stage_config

from _power_inputs import pilot_run, tiny_with_apriori

GAZE = "  gaze: {participants: [1, 2], replications: 2, difference: 0.3}\n"


def _powered(folder, *flags, apriori: str = GAZE):
    """The tiny protocol in ``folder`` after ``study power FLAGS``: the report's slice, plan and a table writer."""
    protocol = tiny_with_apriori(folder, apriori)
    protocol.write_text(protocol.read_text().replace("models: {folds: 3}", "models: {folds: 3, n_jobs: 1}"))
    assert main(["power", str(protocol), "--quiet", *flags]) == 0
    config = stage_config(load_protocol(protocol), "report")
    return config, load_plan(config.analysis.plan), TableWriter(folder)  # writes folder/tables/


@pytest.fixture(scope="module")
def piloted(tmp_path_factory):
    """After ``study power --pilot RUN``: the folder and :func:`_powered`'s three."""
    folder = tmp_path_factory.mktemp("piloted")
    return folder, *_powered(folder, "--pilot", str(pilot_run(folder)))


@pytest.fixture(scope="module")
def gazed(tmp_path_factory):
    """After ``study power --gaze`` (1 and 2 participants, 2 replications)."""
    folder = tmp_path_factory.mktemp("gazed")
    return folder, *_powered(folder, "--gaze")


def test_the_apriori_section_shows_the_simulated_ordinal_power_where_study_power_simulated_it(tmp_path):
    config, plan, tables = _powered(tmp_path, apriori="  ordinal: {simulations: 2, sizes: [10], studies_per_job: 1}\n")
    section = apriori_section(config, plan, tables, tmp_path / "assets")
    text = " ".join(section.paragraphs)
    assert "2 studies simulated per size" in text and "2 jobs on the local engine" in text
    shown = pd.read_csv(tmp_path / "tables" / "apriori_ordinal.csv")
    written = pd.read_csv(tmp_path / "runs" / "tiny" / "power" / "ordinal_power.csv")
    assert len(shown) == 6 and shown["power"].tolist() == written["power"].tolist()
    assert shown["mc_error"].tolist() == written["mc_error"].tolist()


def test_the_slice_names_the_power_folder_so_the_report_reruns_after_study_power(piloted):
    folder, config, _, _ = piloted
    assert config.power == folder / "runs" / "tiny" / "power" / "power.json"
    written = {path.name for path in config.power.parent.iterdir()}
    declared = {p.pattern for p in POWER_PUBLISHES}
    assert written <= declared and {p.pattern for p in POWER_PUBLISHES if not p.optional} | {"pilot.csv"} == written
    # ... but a power analysis is no setting of the study: the preregistration's comparison leaves it out
    assert "power" not in report_settings(config) and "analysis" in report_settings(config)


def test_the_apriori_section_shows_the_pilots_effects_beside_the_plans_and_says_which_it_uses(piloted):
    folder, config, plan, tables = piloted
    section = apriori_section(config, plan, tables, folder / "assets")
    assert section is not None
    text = " ".join(section.paragraphs)
    assert "pilot" in text and "use the plan's assumptions, not the pilot's" in text and "Albers & Lakens" in text
    assert "another version of the analysis plan" not in text
    both = pd.read_csv(folder / "tables" / "apriori_pilot.csv", dtype={"statement": str}).set_index(
        ["statement", "effect"]
    )
    piloted = pd.read_csv(folder / "runs" / "tiny" / "power" / "apriori.csv", dtype={"statement": str})
    piloted = piloted.set_index(["statement", "effect"])
    assert len(both) == 30
    assert both["f_pilot"].to_numpy() == pytest.approx(piloted.loc[both.index, "f"].to_numpy())
    assert both["n_required_pilot"].tolist() == piloted.loc[both.index, "n_required"].tolist()
    # the plan's own: f = 0.25 everywhere, 60 and 165 respondents (study power's table without a pilot)
    assert set(both["f_plan"]) == {0.25}
    assert both.loc[("s1", "within"), "n_required_plan"] == 60
    assert both.loc[("s1", "between"), "n_required_plan"] == 165
    estimates = pd.read_csv(folder / "tables" / "pilot_estimates.csv", dtype={"statement": str})
    assert len(estimates) == 40 and set(estimates["n"]) == {2}


@pytest.mark.slow  # the simulation and the folds of 2 x 2 groups: about 15 s
def test_the_gaze_section_shows_the_folds_table_and_the_participants_needed(gazed):
    folder, config, plan, tables = gazed
    assert apriori_section(config, plan, tables, folder / "assets") is not None  # no pilot: no pilot table
    assert not (folder / "tables" / "apriori_pilot.csv").exists()
    written = {path.name for path in config.power.parent.iterdir()}
    assert {"gaze_power.csv", "gaze_power_folds.csv", "gaze_power_needed.csv", "gaze_power.json"} <= written
    assert (folder / "runs" / "tiny" / "power" / "gaze_power.svg").read_text().startswith("<?xml")
    assert written <= {p.pattern for p in POWER_PUBLISHES}
    found = load_gaze_power(folder / "runs" / "tiny" / "power")
    assert found is not None and not found.networks
    # 3 datasets x 3 pairs of majority, nearest and oracle x 2 counts
    assert len(found.summary) == 18 and set(found.summary["n_participants"]) == {1, 2}
    assert len(found.needed) == 9 and found.settings.difference == 0.3
    section = gaze_power_section(config, tables, folder / "assets")
    assert section is not None and section.origin == "simulated"
    text = " ".join(section.paragraphs)
    assert section.figures[0]["src"] == "assets/plots/gaze_power.svg"
    assert (folder / "assets" / "plots" / "gaze_power.svg").read_text().startswith("<?xml")
    assert "Nadeau & Bengio 2003" in text and "no network was trained" in text
    shown = pd.read_csv(folder / "tables" / "gaze_power.csv")
    pd.testing.assert_frame_equal(shown, found.summary)
    needed = pd.read_csv(folder / "tables" / "gaze_power_needed.csv")
    assert needed["n_required"].dropna().isin([1, 2]).all()
    folds = pd.read_csv(folder / "runs" / "tiny" / "power" / "gaze_power_folds.csv")
    assert len(folds) == 2 * 2 * 3 * 3 * 3  # counts x replications x datasets x models x folds


def test_without_study_power_the_report_has_no_gaze_section(tmp_path):
    from _tiny_protocol import write_tiny

    config = stage_config(load_protocol(write_tiny(tmp_path)), "report")
    assert config.power is None
    assert gaze_power_section(config, TableWriter(tmp_path), tmp_path / "assets") is None
