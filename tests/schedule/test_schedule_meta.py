"""``meta.json`` read back as the record the schedule stage wrote, and a broken one refused in one line."""

from __future__ import annotations

import json

import pytest

from study.errors import DataError
from study.schedule import ScheduleMeta, load_meta
from study.schedule.files import META_JSON
from study.schedule.model import SCREEN_FEATURES, SCREEN_TARGETS

META = ScheduleMeta("screen", 24.0, 48, SCREEN_FEATURES, SCREEN_TARGETS)
REWRITE = "; the schedule stage writes it: rerun it (study run PROTOCOL --force schedule)"


def test_the_record_written_reads_back_equal(tmp_path):
    (tmp_path / "screen").mkdir()
    (tmp_path / "screen" / META_JSON).write_text(META.to_json())
    back = load_meta(tmp_path, "screen")
    assert back == META and back.target_names[-1] == "box" and back.n_frames / back.rate_hz == 2.0
    # the file is the mapping the stage always wrote: these keys, in this order, names as lists
    assert list(json.loads(META.to_json())) == ["experiment", "rate_hz", "n_frames", "feature_names", "target_names"]
    assert json.loads(META.to_json())["target_names"] == list(SCREEN_TARGETS)


def test_a_whole_number_rate_reads_as_a_float(tmp_path):
    (tmp_path / META_JSON).write_text(META.to_json().replace('"rate_hz": 24.0', '"rate_hz": 24'))
    assert ScheduleMeta.load(tmp_path).rate_hz == 24.0


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"rate_hz": "24"}, "rate_hz: must be a number, got '24'"),
        ({"n_frames": 48.0}, "n_frames: must be an integer, got 48.0"),
        ({"target_names": ["person_1", 2]}, "target_names[1]: must be a string, got 2"),
        ({"experiment": None}, "experiment: must be a string"),
    ],
)
def test_a_broken_file_is_one_line_naming_the_first_bad_key(tmp_path, change, problem):
    path = tmp_path / META_JSON
    path.write_text(json.dumps(json.loads(META.to_json()) | change))
    with pytest.raises(DataError) as caught:
        ScheduleMeta.load(tmp_path)
    assert str(caught.value) == f"{path}: {problem}{REWRITE}"


def test_a_missing_key_and_a_missing_file(tmp_path):
    path = tmp_path / "vr" / META_JSON
    path.parent.mkdir()
    path.write_text(json.dumps({k: v for k, v in json.loads(META.to_json()).items() if k != "rate_hz"}))
    with pytest.raises(DataError, match=r"meta\.json: rate_hz: required key is missing; the schedule stage"):
        load_meta(tmp_path, "vr")
    with pytest.raises(
        DataError,
        match=r"screen/meta\.json: missing; the schedule stage writes it: "
        r"rerun it \(study run PROTOCOL --force schedule\)$",
    ):
        load_meta(tmp_path, "screen")
