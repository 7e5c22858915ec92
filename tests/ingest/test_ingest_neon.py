"""Pupil Labs Neon recording folders: the vendor's demo recording and a folder written from the format's manual.

The demo recording is pl-neon-recording's ``tests/data/demo_recording`` (MIT, fixtures/neon/LICENSE), without
its videos; ``pupil_labs.neon_recording`` (the vendor's reader) is the reference for what the files hold.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pupil_labs.neon_recording as nr
import pytest
from _tracker_files import NEON_EPOCH_NS, write_neon

from study.errors import DataError
from study.ingest.clip import clip_start_sync
from study.ingest.eyelink import read_eyelink
from study.ingest.formats import detect_format, read_screen_recording, recording_files
from study.ingest.neon import read_neon, scene_camera_deg

DEMO = Path(__file__).parent / "fixtures" / "neon" / "demo_recording"


def test_demo_recording_samples_are_the_raw_files():
    assert detect_format(DEMO) == "neon" and detect_format(DEMO / "info.json") == "neon"
    rec = read_neon(DEMO / "info.json")
    # gaze_200hz.raw: float32 x, y per sample; gaze_200hz.time: int64 ns (the 200 Hz stream wins over ps1).
    raw = np.fromfile(DEMO / "gaze_200hz.raw", "<f4").reshape(-1, 2)
    time_ns = np.fromfile(DEMO / "gaze_200hz.time", "<i8")
    assert len(rec.samples) == len(raw) == 1788 and rec.rate_hz == 200.0
    np.testing.assert_allclose(rec.samples["time_ms"].to_numpy(), time_ns / 1e6, rtol=0, atol=1e-3)
    assert rec.samples["time_ms"].iloc[0] == pytest.approx(1760676790465.965534, abs=1e-3)
    valid = rec.samples["x_px"].notna().to_numpy()
    np.testing.assert_array_equal(rec.samples["x_px"].to_numpy()[valid], raw[valid, 0].astype(np.float64))
    assert rec.samples["x_px"].iloc[0] == pytest.approx(719.7832, abs=1e-4)
    assert dict(rec.header) == {
        "TRACKER": "Pupil Labs Neon",
        "SERIAL": "578846",
        "APP_VERSION": "2.9.19-stage",
        "RECORDING_ID": "d69bb34f-a63c-4a5c-8c52-5129b3082654",
        "GAZE_SPACE": "scene camera (px, origin top left)",
    }


def test_demo_recording_events_blinks_invalidate_and_messages():
    rec = read_neon(DEMO)
    vendor = nr.load(DEMO)
    kinds = rec.events["kind"].value_counts().to_dict()
    assert kinds == {"fixation": len(vendor.fixations), "saccade": len(vendor.saccades), "blink": 2}
    assert kinds == {"fixation": 23, "saccade": 22, "blink": 2}
    first = rec.events[rec.events["kind"] == "fixation"].iloc[0]
    assert first["start_ms"] == pytest.approx(vendor.fixations.start_time[0] / 1e6, abs=1e-3)
    assert first["duration_ms"] == pytest.approx(85.001, abs=1e-3)  # 1760676790676077534 - ...591076534 ns
    # The samples inside the Companion's two blinks are invalid (every sample is worn: worn_200hz.raw is 255).
    t = rec.samples["time_ms"].to_numpy()
    inside = np.zeros(len(t), bool)
    for start, stop in zip(vendor.blinks.start_time, vendor.blinks.stop_time, strict=True):
        inside |= (t >= start / 1e6) & (t <= stop / 1e6)
    assert inside.sum() == 100
    np.testing.assert_array_equal(rec.samples["x_px"].isna().to_numpy(), inside)
    assert rec.messages["text"].tolist() == ["recording.begin", "recording.end"]
    assert rec.messages["time_ms"].iloc[0] == 1760676788219.0  # event.time's first ns / 1e6


def test_demo_recording_degrees_from_the_scene_camera_calibration():
    rec = read_neon(DEMO)
    calibration = nr.load(DEMO).calibration
    assert calibration is not None
    # The principal point (cx, cy of calibration.bin's scene camera matrix) is straight ahead.
    cx, cy = calibration.scene_camera_matrix[0, 2], calibration.scene_camera_matrix[1, 2]
    x, y = scene_camera_deg(np.array([cx]), np.array([cy]), calibration.scene_camera_matrix, np.zeros(8))
    assert abs(x[0]) < 1e-9 and abs(y[0]) < 1e-9
    # The first sample, left of and below the centre: the undistorted angle is within 1 deg of the pinhole's.
    fx = calibration.scene_camera_matrix[0, 0]
    pinhole = np.degrees(np.arctan((rec.samples["x_px"].iloc[0] - cx) / fx))
    assert rec.samples["x_deg"].iloc[0] == pytest.approx(pinhole, abs=1.0) and rec.samples["x_deg"].iloc[0] < 0
    assert rec.samples["x_deg"].isna().sum() == rec.samples["x_px"].isna().sum() == 100


def test_manual_folder_is_read_by_the_vendor_library_and_placed_by_its_clip_start(write_asc, tmp_path):
    lines = ["** TYPE: EDF_FILE BINARY EVENT SAMPLE TAGGED", "START\t1000 \tLEFT\tSAMPLES\tEVENTS"]
    lines += ["SAMPLES\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2"]
    for k in range(120):
        x = "   .\t   .\t    0.0" if 50 <= k < 55 else f" {100.0 + k:.1f}\t {200.0:.1f}\t 1000.0"
        lines.append(f"{1000 + k}\t{x}\t...")
        if k % 40 == 10:
            lines.append(f"MSG\t{1000 + k} !V VFRAME {k // 40 + 1} 0 0 clip.mp4")
    lines.append("END\t1120 \tSAMPLES\tEVENTS\tRES\t38.0\t38.0")
    eyelink = read_eyelink(write_asc(lines))
    info = write_neon(eyelink, tmp_path / "p01")
    vendor = nr.load(info.parent)
    # The vendor's reader reads the folder back: the times, the gaze where valid, the events.
    assert len(vendor.gaze) == 120 and int(vendor.gaze.time[0]) == NEON_EPOCH_NS + 1000 * 10**6
    assert vendor.gaze.point[3].tolist() == [103.0, 200.0]
    assert vendor.events.event.tolist() == ["recording.begin", "CLIP_START", "recording.end"]
    rec = read_screen_recording(info)
    assert detect_format(info) == "neon" and rec.rate_hz == 1000.0 and "x_deg" not in rec.samples
    assert rec.samples["x_px"].isna().sum() == 5 and rec.samples["x_px"].iloc[3] == 103.0
    sync = clip_start_sync(rec.messages, 3, 24.0, source=info)
    # CLIP_START at the first VFRAME's 1010 ms: frames 1000/24 ms apart from there.
    np.testing.assert_allclose(
        sync["time_ms"] - NEON_EPOCH_NS // 10**6, [1010, 1010 + 1000 / 24, 1010 + 2000 / 24], rtol=0, atol=1e-3
    )
    folder, files = recording_files(info)
    assert folder == info.parent and files[0] == info
    assert sorted(f.name for f in files[1:]) == [
        "event.time",
        "event.txt",
        "gaze ps1.raw",
        "gaze ps1.time",
        "worn ps1.raw",
    ]


def test_a_folder_without_gaze_or_without_info_is_refused(tmp_path):
    shutil.copytree(DEMO, tmp_path / "rec")
    for name in ("gaze_200hz.raw", "gaze_200hz.time", "gaze ps1.raw", "gaze ps1.time"):
        (tmp_path / "rec" / name).unlink()
    with pytest.raises(DataError, match=r"rec: the Neon recording's gaze stream cannot be read \(No gaze data found\)"):
        read_neon(tmp_path / "rec")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "info.json").write_text('{"recording_id": "x"}')
    assert detect_format(tmp_path / "other" / "info.json") != "neon"
    with pytest.raises(DataError, match=r"other: not a Neon recording folder \(expected its info.json"):
        read_neon(tmp_path / "other")
    shutil.copytree(DEMO, tmp_path / "cut")
    (tmp_path / "cut" / "calibration.bin").write_bytes(b"\x01" * 40)  # (803 bytes in a real one)
    with pytest.raises(DataError, match=r"cut/calibration.bin: not a Neon camera calibration"):
        read_neon(tmp_path / "cut")
