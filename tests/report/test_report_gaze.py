"""The report's gaze validation table: a report built from the tiny run's participants shows validation.py's rows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from study.participants.files import load_labels
from study.participants.validation import PUBLISHED, gaze_statistics, validation_rows
from study.report.build import build_report
from study.report.gaze import gaze_validation_table
from study.runner import STAGES, stage_config, stage_dir
from study.schedule.model import load_schedules
from study.seeds import derive_seed
from study.stimuli.files import load_aois

from _report_data import make_run

REAL = ("schedule", "stimuli", "participants")
"""The stages whose folders come from the tiny protocol's real run (the others are the hand-made run's)."""


@pytest.fixture(scope="module")
def report(tmp_path_factory, tiny_run):
    """(config, inputs, output folder) of a report of the hand-made run with the tiny run's first stages."""
    root = tmp_path_factory.mktemp("gaze")
    protocol = make_run(root, name="gaze", clmm=False)
    inputs = {s.name: stage_dir(protocol, s.name) for s in STAGES if s.name != "report"}
    inputs.update({stage: tiny_run / "runs" / "tiny" / stage for stage in REAL})
    config = stage_config(protocol, "report")
    output = root / "page"
    output.mkdir()
    build_report(config, inputs, output)
    return config, inputs, output


@pytest.mark.parametrize("experiment", ["screen", "vr"])
def test_the_validation_table_holds_validation_pys_rows_on_the_same_labels(report, experiment):
    config, inputs, output = report
    table = pd.read_csv(output / "tables" / f"gaze_validation_{experiment}.csv", keep_default_na=False)
    schedule = load_schedules(inputs["schedule"])[experiment]
    tracks = load_aois(inputs["stimuli"], experiment, tuple(schedule.target_names))
    labels, _ = load_labels(inputs["participants"], experiment)
    stats = gaze_statistics(labels, schedule, tracks, derive_seed(config.study.seed, "validation", experiment))
    rows = validation_rows(stats)
    assert table["statistic"].tolist() == [r.statistic for r in rows]
    assert table["simulated"].tolist() == [r.value for r in rows]
    assert table["people (published)"].tolist() == [r.published for r in rows]
    assert PUBLISHED["anticipation"].source in table["source"].tolist()
    # The agreement row, counted here from the labels: the share of labelled frames on their frame's majority.
    labelled = labels >= 0
    majority = (
        sum(np.bincount(column[column >= 0]).max() for column in labels.T if (column >= 0).any()) / labelled.sum()
    )
    assert table["simulated"].iloc[-1] == f"{majority:.1%}"
    page = (output / "index.html").read_text(encoding="utf-8")
    assert f"tables/gaze_validation_{experiment}.csv" in page and "simulated participants&#39; gaze" in page


def test_a_recorded_group_gets_the_same_rows_under_its_own_name(report):
    config, inputs, output = report
    folders = (inputs["participants"], inputs["schedule"], inputs["stimuli"])
    recorded = gaze_validation_table(*folders, "vr", config.study.seed, simulated=False)
    simulated = pd.read_csv(output / "tables" / "gaze_validation_vr.csv", keep_default_na=False)
    assert list(recorded.columns) == ["statistic", "recorded", "people (published)", "source"]
    assert recorded["recorded"].tolist() == simulated["simulated"].tolist()
