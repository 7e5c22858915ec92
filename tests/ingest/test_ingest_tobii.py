"""Tobii Pro Lab TSV exports and Titta's Tobii Pro SDK gaze stream, on files written from their manuals."""

from __future__ import annotations

import os
import pickle
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from study.errors import DataError
from study.ingest import bin_to_frames
from study.ingest.clip import clip_start_sync
from study.ingest.formats import detect_format
from study.ingest.tobii import read_titta, read_titta_hdf5, read_tobii_pro_lab

FIXTURES = Path(__file__).parent / "fixtures" / "tobii"
PRO_LAB = FIXTURES / "pro_lab_manual.tsv"
TITTA = FIXTURES / "titta_manual.tsv"


def test_pro_lab_export_samples_validity_and_decimal_commas():
    rec = read_tobii_pro_lab(PRO_LAB)
    # 8 'Eye Tracker' rows of 14 data rows (4 event rows, 1 Mouse row, 1 RecordingStart).
    assert len(rec.samples) == 8 and rec.blocks["eyes"].tolist() == ["LR"]
    # Recording timestamp [μs] 8333 -> 8.333 ms; the file's 959,0 and 3,12 (decimal commas).
    assert rec.samples["time_ms"].iloc[0] == pytest.approx(8.333)
    assert rec.samples["x_left_px"].iloc[0] == 959.0 and rec.samples["pupil_left"].iloc[0] == 3.12
    assert rec.rate_hz == 120.0
    # Row 3: left Invalid (no gaze), right Valid 962,3 -> the binocular gaze is the right eye's.
    assert np.isnan(rec.samples["x_left_px"].iloc[2]) and rec.gaze()["x_px"].iloc[2] == 962.3
    # EyesNotFound row: no eye valid, missing (not a blink).
    gaze = rec.gaze()
    assert np.isnan(gaze["x_px"].iloc[5]) and not gaze["blink"].iloc[5]
    assert gaze["x_px"].iloc[0] == pytest.approx((959.0 + 962.0) / 2)


def test_pro_lab_events_and_messages_from_the_event_rows():
    rec = read_tobii_pro_lab(PRO_LAB)
    assert rec.messages["text"].tolist() == [
        "RecordingStart",
        "VideoStimulusStart animation_2d.mp4",
        "VideoStimulusEnd animation_2d.mp4",
        "RecordingEnd",
    ]
    assert rec.messages["time_ms"].tolist() == [0.0, 10.0, 70.0, 75.0]
    assert rec.messages["line"].tolist() == [2, 4, 13, 14]
    # The export's own filter: fixation 1 (3 samples), saccade 1 (2), fixation 2 (2); EyesNotFound is no event.
    events = rec.events
    assert events["kind"].tolist() == ["fixation", "saccade", "fixation"]
    assert events["start_ms"].tolist() == pytest.approx([8.333, 33.333, 58.333])
    assert events["end_ms"].tolist() == pytest.approx([25.0, 41.667, 66.667])


def test_pro_lab_clip_start_places_every_frame():
    rec = read_tobii_pro_lab(PRO_LAB)
    assert len(rec.frame_sync) == 0  # no per-frame messages
    sync = clip_start_sync(rec.messages, 2, 24.0, source=rec.path)
    assert sync["time_ms"].tolist() == pytest.approx([10.0, 10.0 + 1000 / 24])
    assert sync["video"].tolist() == ["animation_2d.mp4"] * 2
    # Two starts of the clip cannot both be the stimulus: refused, naming the second start's line.
    twice = rec.messages.assign(text=["VideoStimulusStart a.mp4", "VideoStimulusStart a.mp4", "x", "y"])
    with pytest.raises(DataError, match=r"pro_lab_manual.tsv:4: 2 clip-start messages"):
        clip_start_sync(twice, 2, 24.0, source=rec.path)


def test_pro_lab_frames_bin_over_the_clip_start(tmp_path):
    # 1200 samples at 120 Hz with x = sample index; the clip starts at sample 12 (100 ms).
    lines = ["Recording timestamp [ms]\tSensor\tEvent\tEvent value\tGaze point X [DACS px]\tGaze point Y [DACS px]"]
    for i in range(1200):
        if i == 12:
            lines.append(f"{i * 1000 / 120:.4f}\t\tVideoStimulusStart\tclip.mp4\t\t")
        lines.append(f"{i * 1000 / 120:.4f}\tEye Tracker\t\t\t{i}\t500")
    path = tmp_path / "p.tsv"
    path.write_text("\n".join(lines) + "\n")
    rec = read_tobii_pro_lab(path)
    sync = clip_start_sync(rec.messages, 10, 24.0)
    frames = bin_to_frames(rec, sync, 10, fps=24.0)
    # 120 Hz / 24 fps = 5 samples a frame, the first frame from sample 12.
    assert frames["n_samples"].tolist() == [5] * 10
    assert frames["x_px"].tolist() == pytest.approx([14.0 + 5 * k for k in range(10)])


_PRO_LAB_HEADER = "Recording timestamp [ms]\tSensor\tGaze point X [DACS px]\tGaze point Y [DACS px]\n"
_TITTA_HEADER = (
    "system_time_stamp\tleft_gaze_point_on_display_area_x\tleft_gaze_point_on_display_area_y\tleft_gaze_point_valid\n"
)


@pytest.mark.parametrize(
    ("reader", "text", "message"),
    [
        (
            read_tobii_pro_lab,
            _PRO_LAB_HEADER + "0\tEye Tracker\t1\t2\n4\tEye Tracker\tabc\t2\n",
            ":3: column 'Gaze point X [DACS px]' has a non-numeric",
        ),
        (
            read_tobii_pro_lab,
            _PRO_LAB_HEADER + "4\tEye Tracker\t1\t2\n4\tEye Tracker\t1\t2\n",
            ":3: Recording timestamp 4 ms is not after",
        ),
        (read_tobii_pro_lab, "Timestamp\tX\n0\t1\n", ":1: not a Tobii Pro Lab TSV export: no column"),
        (read_titta, _TITTA_HEADER + "10\t0.5\t0.5\tmaybe\n", ":2: column 'left_gaze_point_valid' must be 1/0"),
    ],
)
def test_refusals_name_file_and_line(tmp_path, reader, text, message):
    path = tmp_path / "bad.tsv"
    path.write_text(text)
    with pytest.raises(DataError, match=re.escape(f"{path}{message}")):
        reader(path)


def test_tobii_studio_names_and_validity_codes(tmp_path):
    path = tmp_path / "studio.tsv"
    path.write_text(
        "RecordingTimestamp\tStudioEvent\tStudioEventData\tGazePointLeftX (ADCSpx)\tGazePointLeftY (ADCSpx)\t"
        "GazePointRightX (ADCSpx)\tGazePointRightY (ADCSpx)\tValidityLeft\tValidityRight\n"
        "0\tVideoStimulusStart\tclip.avi\t\t\t\t\t\t\n"
        "0\t\t\t100\t200\t110\t210\t0\t0\n"
        "17\t\t\t100\t200\t110\t210\t4\t1\n"
    )
    assert detect_format(path) == "tobii_pro_lab"
    rec = read_tobii_pro_lab(path)
    assert rec.gaze()["x_px"].tolist() == [105.0, 110.0]  # code 4: left missing; 1: right valid
    assert rec.messages["text"].tolist() == ["VideoStimulusStart clip.avi"]


def test_titta_gaze_stream_scaled_to_the_screen_with_its_messages():
    assert detect_format(TITTA) == "titta"
    rec = read_titta(TITTA, screen_px=(1920, 1080))
    assert len(rec.samples) == 6 and rec.blocks["eyes"].tolist() == ["LR"]
    # system_time_stamp 52311004123 us -> ms; 0.5001 of 1920 px.
    assert rec.samples["time_ms"].iloc[0] == 52311004.123
    assert rec.samples["x_left_px"].iloc[0] == pytest.approx(0.5001 * 1920)
    assert rec.samples["pupil_right"].iloc[0] == 3.18
    assert np.isnan(rec.samples["x_left_px"].iloc[2]) and not np.isnan(rec.samples["x_right_px"].iloc[2])
    assert rec.gaze()["x_px"].isna().tolist() == [False, False, False, True, False, False]
    assert rec.rate_hz == 600.0
    assert rec.messages["text"].tolist()[1] == "!V VFRAME 1 0 0 animation_2d.mp4"
    assert rec.frame_sync[["frame", "time_ms"]].to_numpy().tolist() == [[1, 52311006.123], [2, 52311010.123]]


TITTA_H5 = FIXTURES / "titta_manual.h5"


def test_titta_hdf5_file_reads_as_its_tsv():
    # The same buffers saved by pandas' to_hdf, as Titta's save_data writes them (read here with h5py).
    assert detect_format(TITTA_H5) == "titta_hdf5"
    from_h5, from_tsv = read_titta_hdf5(TITTA_H5), read_titta(TITTA)
    pd.testing.assert_frame_equal(from_h5.samples, from_tsv.samples)
    assert from_h5.messages["text"].tolist() == from_tsv.messages["text"].tolist()
    assert from_h5.messages["line"].tolist() == [1, 2, 3, 4]  # rows of /msg
    assert from_h5.frame_sync["time_ms"].tolist() == [52311006.123, 52311010.123]


def test_titta_hdf5_refuses_a_pickle_that_is_not_an_array(tmp_path):
    path = tmp_path / "evil.h5"
    shutil.copy(TITTA_H5, path)
    payload = pickle.dumps(os.system)  # (a function, never called: its name is what is refused)
    with h5py.File(path, "a") as file:
        attrs = dict(file["msg/block1_values"].attrs)
        del file["msg/block1_values"]
        data = file.create_dataset("msg/block1_values", (1,), dtype=h5py.vlen_dtype(np.uint8))
        data[0] = np.frombuffer(payload, np.uint8)
        data.attrs.update(attrs)
    with pytest.raises(DataError, match=re.escape(f"{path}: /msg/block1_values cannot be read (posix.system is not")):
        read_titta_hdf5(path)
    bad = tmp_path / "text.h5"
    bad.write_text("not hdf5")
    with pytest.raises(DataError, match=re.escape(f"{bad}: not a Titta HDF5 file (not an HDF5 file")):
        read_titta_hdf5(bad)


def test_a_clip_end_that_disagrees_with_the_frames_is_refused():
    rec = read_tobii_pro_lab(PRO_LAB)
    # VideoStimulusEnd comes 60 ms after the start: 1.44 frames at 24 fps (2 frames expected: within 2 frames).
    assert len(clip_start_sync(rec.messages, 2, 24.0)) == 2
    with pytest.raises(
        DataError, match=r"pro_lab_manual.tsv:13: the clip ran 60 ms .* its 10 frames at 24 fps take 417"
    ):
        clip_start_sync(rec.messages, 10, 24.0, source=rec.path)
