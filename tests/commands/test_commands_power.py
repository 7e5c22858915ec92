"""``study power PROTOCOL``: the a-priori table printed and written into the run folder."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from study.analysis.apriori import Design, rm_power
from study.analysis.files import load_power_settings
from study.cli import main

from _dask_cluster import local_cluster
from _power_inputs import PILOT, pilot_run, tiny_with_apriori
from _tiny_protocol import write_tiny


def test_study_power_prints_and_writes_the_table(tmp_path, capsys):
    protocol = write_tiny(tmp_path)  # the package's paper plan: f = 0.25 everywhere, Holm over ten statements
    assert main(["power", str(protocol)]) == 0
    out = capsys.readouterr().out
    folder = tmp_path / "runs" / "tiny" / "power"
    assert "power analysis written to" in out and str(folder.name) in out
    table = pd.read_csv(folder / "apriori.csv", dtype={"statement": str})
    assert table["statement"].tolist() == [f"s{i}" for i in range(1, 11) for _ in range(3)]
    # 12 experts and 24 novices planned (the paper's): N in multiples of 3, alpha 0.05 / 10
    s1 = table[table["statement"] == "s1"].set_index("effect")
    assert s1.loc["between", "n_required"] == 165 and s1.loc["within", "n_required"] == 60
    assert s1.loc["within", "power_planned"] == pytest.approx(
        float(rm_power("within", 0.25, 36, Design(2, 2, 0.5), 0.005))
    )
    assert "60" in out and "165" in out and "0.508" in out
    curves = pd.read_csv(folder / "apriori_curves.csv", dtype={"statement": str})
    assert (curves["n_total"] % 3 == 0).all() and curves["n_total"].max() >= 165
    settings = load_power_settings(folder)
    assert settings.planned == {"novice": 24, "expert": 12} and len(settings.statements) == 10
    assert settings.ordinal_jobs is None and set(settings.outputs) == {
        "apriori.csv",
        "apriori_curves.csv",
        "apriori_curves.svg",
    }
    assert (folder / "apriori_curves.svg").stat().st_size > 1000


def test_study_power_without_an_apriori_section_is_one_line(tmp_path, capsys):
    plan = tmp_path / "plan.yaml"
    plan.write_text(
        "name: p\nfactors:\n  within: {name: model, levels: {screen: 2D, vr: VR}}\n"
        "  between: {name: knowledge, levels: {novice: N, expert: E}}\n",
        encoding="utf-8",
    )
    protocol = write_tiny(tmp_path)
    protocol.write_text(protocol.read_text() + "analysis: {plan: plan.yaml}\n", encoding="utf-8")
    assert main(["power", str(protocol)]) == 2
    err = capsys.readouterr().err
    assert "plan.yaml: apriori: the analysis plan declares no a-priori power" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "runs" / "tiny" / "power").exists()


def test_study_power_simulates_the_clmm_where_the_plan_asks(tmp_path, capsys):
    protocol = tiny_with_apriori(tmp_path, "  ordinal: {simulations: 2, sizes: [12]}\n")
    assert main(["power", str(protocol), "--quiet"]) == 0
    out = capsys.readouterr().out
    table = pd.read_csv(tmp_path / "runs" / "tiny" / "power" / "ordinal_power.csv")
    assert len(table) == 6 and set(table["method"]) == {"clmm", "art"} and set(table["n_total"]) == {12}
    assert set(table["simulations"]) == {2} and "ordinal power by simulation" in out


def test_study_power_runs_the_clmm_simulations_on_the_scheduler_it_is_given(tmp_path, capsys):
    ordinal = "  ordinal: {simulations: 2, sizes: [10], studies_per_job: 1}\n"  # two jobs of one study
    tables, engines = {}, {}
    with local_cluster() as cluster:
        for where in ("local", cluster.scheduler_address):
            folder = tmp_path / ("dask" if "://" in where else where)
            folder.mkdir()
            protocol = tiny_with_apriori(folder, ordinal)
            assert main(["power", str(protocol), "--quiet", "--scheduler", where]) == 0
            power = folder / "runs" / "tiny" / "power"
            tables[where] = (power / "ordinal_power.csv").read_bytes()
            engines[where] = load_power_settings(power).ordinal_jobs
    assert tables["local"] == tables[cluster.scheduler_address]
    local, dask = engines["local"], engines[cluster.scheduler_address]
    assert local is not None and local.engine["kind"] == "local" and local.jobs == 2
    assert dask is not None and (dask.engine["kind"], dask.engine["scheduler"], dask.jobs) == (
        "dask",
        cluster.scheduler_address,
        2,
    )
    assert dask.cpu_s > 0 and len(dask.workers) == 1


@pytest.mark.parametrize(
    ("scheduler", "message"),
    [
        ("tcp://127.0.0.1:9", "models.engine.address: no Dask scheduler answers at tcp://127.0.0.1:9"),
        ("cloud", "--scheduler cloud: expected local, slurm, dask or a scheduler address"),
    ],
)
def test_study_power_refuses_a_scheduler_it_cannot_use_in_one_line(tmp_path, capsys, scheduler, message):
    protocol = tiny_with_apriori(tmp_path, "  ordinal: {simulations: 2, sizes: [10]}\n")
    assert main(["power", str(protocol), "--scheduler", scheduler]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "runs" / "tiny" / "power").exists()


def test_study_power_takes_the_effects_from_apilot_run(tmp_path, capsys):
    protocol = write_tiny(tmp_path)  # the paper plan (its f = 0.25 replaced by the pilot's), 24 novices, 12 experts
    pilot = pilot_run(tmp_path)
    assert main(["power", str(protocol), "--pilot", str(pilot), "--quiet"]) == 0
    out = capsys.readouterr().out
    folder = tmp_path / "runs" / "tiny" / "power"
    estimates = pd.read_csv(folder / "pilot.csv", dtype={"statement": str})
    assert len(estimates) == 40
    s1 = estimates[estimates["statement"] == "s1"].set_index(["within_level", "between_level"])
    assert s1["mean"].to_dict() == {
        ("screen", "novice"): 3,
        ("screen", "expert"): 4,
        ("vr", "novice"): 3.5,
        ("vr", "expert"): 5,
    }
    sd, r = math.sqrt(6.5 / 4), 3 / math.sqrt(10)
    assert s1["sd"].iloc[0] == pytest.approx(sd) and s1["correlation"].iloc[0] == pytest.approx(r)
    assert set(s1["n"]) == {2}
    table = pd.read_csv(folder / "apriori.csv", dtype={"statement": str})
    assert set(table["assumed_from"]) == {"pilot pilot"} and len(table) == 30
    row = table[table["statement"] == "s1"].set_index("effect")
    # G*Power's f from the cell means, the groups weighed 2:1 as planned: the Model means 10/3 and 4 about
    # the grand mean 11/3; the Knowledge means 3.25 and 4.5; the interaction's residuals +-1/12 (novices)
    # and +-1/6 (experts)
    assert row.loc["within", "f"] == pytest.approx((1 / 3) / sd)
    assert row.loc["between", "f"] == pytest.approx(math.sqrt(2 / 3 * (5 / 12) ** 2 + 1 / 3 * (5 / 6) ** 2) / sd)
    assert row.loc["interaction", "f"] == pytest.approx(math.sqrt(2 / 3 / 144 + 1 / 3 / 36) / sd)
    assert table["correlation"].tolist() == pytest.approx([r] * 30)
    assert row.loc["within", "power_planned"] == pytest.approx(
        float(rm_power("within", (1 / 3) / sd, 36, Design(2, 2, r), 0.005))
    )
    settings = load_power_settings(folder)
    assert settings.pilot is not None and settings.pilot.run == str(pilot) and len(settings.pilot.sha256) == 64
    assert settings.apriori["statements"]["s1"]["correlation"] == pytest.approx(r)
    assert "effects from pilot pilot" in out and "2 novice, 2 expert" in out


def test_study_power_without_a_pilot_says_the_effects_are_the_plans(tmp_path):
    protocol = write_tiny(tmp_path)
    assert main(["power", str(protocol), "--quiet"]) == 0
    table = pd.read_csv(tmp_path / "runs" / "tiny" / "power" / "apriori.csv")
    assert set(table["assumed_from"]) == {"plan"}
    assert load_power_settings(tmp_path / "runs" / "tiny" / "power").pilot is None


@pytest.mark.parametrize(
    ("people", "message"),
    [
        (None, "pilot/survey is not a completed survey stage"),
        (PILOT[:3], "statement s1: 1 expert with a rating under every model level; a pilot needs at least 2 per group"),
        ([(w, g, 3, 3) for w, g, _, _ in PILOT], "statement s1: the ratings do not vary within a cell"),
    ],
)
def test_study_power_refuses_a_pilot_it_cannot_estimate_in_one_line(tmp_path, capsys, people, message):
    protocol = write_tiny(tmp_path)
    pilot = pilot_run(tmp_path, people) if people is not None else tmp_path / "pilot"
    assert main(["power", str(protocol), "--pilot", str(pilot), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "runs" / "tiny" / "power").exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--models", "lstm,transformer"], "--models applies to --gaze only"),
        (["--gaze", "--models", "lstm,gru"], "--models: unknown gru (expected some of lstm, transformer,"),
        (["--gaze", "--models", "lstm"], "--models: name at least two different models to compare, got lstm"),
    ],
)
def test_study_power_refuses_models_it_cannot_compare_in_one_line(tmp_path, capsys, flags, message):
    protocol = write_tiny(tmp_path)
    assert main(["power", str(protocol), "--quiet", *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "runs" / "tiny" / "power").exists()
