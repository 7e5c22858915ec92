"""``power.json`` and ``gaze_power.json`` read back as the records ``study power`` wrote; a broken one in one line."""

from __future__ import annotations

import json
from dataclasses import replace

import pandas as pd
import pytest

from study.analysis.files import GAZE_POWER_JSON, POWER_SETTINGS, load_gaze_power, load_power_settings
from study.analysis.power_meta import GazePowerSettings, OrdinalJobs, PilotSource, PowerRecord
from study.errors import DataError

RECORD = PowerRecord(
    protocol="/study/tiny.yaml",
    plan="/study/plan.yaml",
    plan_sha256="a" * 64,
    statements=["s1", "s2"],
    planned={"novice": 24, "expert": 12},
    alpha=0.05,
    corrections=["holm"],
    apriori={"target": 0.8, "statements": {"s1": {"f": 0.25, "correlation": 0.5}}, "ordinal": None},
    seconds=1.25,
    ordinal_jobs=OrdinalJobs({"kind": "local", "workers": 1}, jobs=2, wall_s=0.5, cpu_s=0.4, workers=["host:1"]),
    pilot=PilotSource("/runs/pilot", "/runs/pilot/survey/responses.csv", "b" * 64),
    outputs={"apriori.csv": "c" * 64},
)
GAZE = GazePowerSettings(
    models=["majority", "oracle"],
    networks=False,
    note="no network was trained",
    participants=[1, 2],
    replications=2,
    difference=0.3,
    target=0.8,
    alpha=0.05,
    folds=3,
    test="corrected resampled t-test",
    seed=7,
    seconds=0.5,
)


def test_power_json_written_reads_back_equal_and_as_the_same_bytes(tmp_path):
    (tmp_path / POWER_SETTINGS).write_text(RECORD.to_json())
    back = load_power_settings(tmp_path)
    assert back == RECORD and isinstance(back.pilot, PilotSource) and isinstance(back.ordinal_jobs, OrdinalJobs)
    assert back.to_json() == (tmp_path / POWER_SETTINGS).read_text()
    # without the CLMM and the pilot: null in the file, None read back
    plain = replace(RECORD, ordinal_jobs=None, pilot=None)
    (tmp_path / POWER_SETTINGS).write_text(plain.to_json())
    assert json.loads(plain.to_json())["pilot"] is None and load_power_settings(tmp_path) == plain


def test_gaze_power_json_reads_back_with_its_tables(tmp_path):
    (tmp_path / GAZE_POWER_JSON).write_text(GAZE.to_json())
    pd.DataFrame({"n_participants": [1, 2]}).to_csv(tmp_path / "gaze_power.csv", index=False)
    pd.DataFrame({"n_required": [2]}).to_csv(tmp_path / "gaze_power_needed.csv", index=False)
    found = load_gaze_power(tmp_path)
    assert found is not None and found.settings == GAZE and not found.networks
    assert found.settings.to_json() == GAZE.to_json() and len(found.summary) == 2


POWER_REWRITE = "; study power writes it: rerun it (study power PROTOCOL)"


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (lambda d: d.update(alpha="0.05"), "alpha: must be a number, got '0.05'"),
        (lambda d: d["planned"].update(expert=12.0), "planned.expert: must be an integer, got 12.0"),
        (lambda d: d["pilot"].pop("sha256"), "pilot.sha256: required key is missing"),
        (lambda d: d["ordinal_jobs"].update(jobs=True), "ordinal_jobs.jobs: must be an integer, got True"),
    ],
)
def test_a_broken_power_json_is_one_line_naming_the_first_bad_key(tmp_path, change, problem):
    data = json.loads(RECORD.to_json())
    change(data)
    path = tmp_path / POWER_SETTINGS
    path.write_text(json.dumps(data))
    with pytest.raises(DataError) as caught:
        load_power_settings(tmp_path)
    assert str(caught.value) == f"{path}: {problem}{POWER_REWRITE}"


def test_a_broken_gaze_power_json_names_its_key_and_says_to_rerun_with_gaze(tmp_path):
    path = tmp_path / GAZE_POWER_JSON
    path.write_text(GAZE.to_json().replace('"replications": 2', '"replications": "2"'))
    with pytest.raises(DataError) as caught:
        load_gaze_power(tmp_path)
    assert str(caught.value) == (
        f"{path}: replications: must be an integer, got '2'; study power --gaze writes it: rerun it "
        "(study power PROTOCOL --gaze)"
    )


def test_a_missing_power_json_is_one_line(tmp_path):
    with pytest.raises(
        DataError, match=r"power\.json: missing; study power writes it: rerun it \(study power PROTOCOL\)$"
    ):
        load_power_settings(tmp_path)
    assert load_gaze_power(tmp_path) is None  # --gaze did not run
