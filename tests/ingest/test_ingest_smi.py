"""SMI BeGaze text exports: pymovements' example and a binocular file written from the manual."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from study.errors import DataError
from study.ingest.formats import detect_format
from study.ingest.smi import read_begaze

FIXTURES = Path(__file__).parent / "fixtures" / "smi"


def test_pymovements_example_samples_messages_and_events():
    path = FIXTURES / "begaze_pymovements.txt"
    assert detect_format(path) == "begaze"
    rec = read_begaze(path)
    # 11 SMP rows, 14 MSG rows; Sample Rate 1000 from the preamble; the left eye only.
    assert len(rec.samples) == 11 and len(rec.messages) == 14
    assert rec.rate_hz == 1000.0 and rec.blocks["eyes"].tolist() == ["L"]
    assert rec.header["Subject"] == "P01" and rec.header["Calibration Area"] == "1680 1050"
    # Time 10000000123 us -> 10000000.123 ms (pymovements' expected times); line 44 is the first sample.
    assert rec.samples["time_ms"].iloc[0] == pytest.approx(10000000.123)
    assert rec.messages["text"].iloc[0] == "START_A" and rec.messages["line"].iloc[0] == 45
    assert rec.messages["time_ms"].iloc[0] == pytest.approx(10000001.123)
    # 850.71 px as in the file; Pupil Confidence 0 on the last three samples: no position there.
    assert rec.samples["x_px"].iloc[0] == 850.71 and rec.samples["pupil"].iloc[0] == 714.0
    assert rec.samples["x_px"].isna().tolist() == [False] * 8 + [True] * 3
    # BeGaze's events, as pymovements reads them: fixation 0-8.123, saccade 11.123-19.123, blink 20.123-21.123.
    ev = rec.events
    assert ev["kind"].tolist() == ["fixation", "saccade", "blink"]
    assert (ev["start_ms"] - 10000000).tolist() == pytest.approx([0.123, 11.123, 20.123])
    assert (ev["end_ms"] - 10000000).tolist() == pytest.approx([8.123, 19.123, 21.123])
    assert rec.gaze()["blink"].tolist() == [False] * 9 + [True] * 2


def test_binocular_manual_file_lost_eye_and_frame_sync():
    rec = read_begaze(FIXTURES / "begaze_manual_binocular.txt")
    assert rec.blocks["eyes"].tolist() == ["LR"] and rec.rate_hz == 250.0 and len(rec.samples) == 6
    s = rec.samples
    # (0, 0) is a lost eye: the left eye on rows 3 and 4; the right eye on row 4 (confidence 0 too).
    assert np.isnan(s["x_left_px"].iloc[2]) and s["x_right_px"].iloc[2] == 963.0
    assert np.isnan(rec.gaze()["x_px"].iloc[3])
    assert rec.frame_sync[["frame", "time_ms", "line"]].to_numpy().tolist() == [[1, 5000002.0, 13]]
    assert sorted(set(zip(rec.events["kind"], rec.events["eye"], strict=True))) == [
        ("blink", "L"),
        ("blink", "R"),
        ("fixation", "L"),
        ("fixation", "R"),
        ("saccade", "L"),
        ("saccade", "R"),
    ]


_HEADER = "## [BeGaze]\nTime\tType\tTrial\tL POR X [px]\tL POR Y [px]\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("Time\tType\n1\tSMP\n", ":1: not an SMI BeGaze text export (it starts 'Time"),
        (_HEADER + "2000\tSMP\t1\t1\t2\n1000\tSMP\t1\t1\t2\n", ":4: Time 1 ms is not after the previous sample's 2 ms"),
        (_HEADER + "1000\tSMP\t1\t1,5x\t2\n", ":3: column 'L POR X [px]' has a non-numeric value"),
    ],
)
def test_refusals(tmp_path, text, message):
    path = tmp_path / "x.txt"
    path.write_text(text)
    with pytest.raises(DataError, match=re.escape(f"{path}{message}")):
        read_begaze(path)
