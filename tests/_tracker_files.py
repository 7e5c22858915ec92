"""One recording written in every tracker's format, for the tests that read each back through its reader.

The writers follow each format's documentation as the readers' modules describe it (study/ingest/tobii.py,
iohub.py, pupil.py, smi.py, eyegaze.py): a monocular EyeLink recording's gaze, validity and frame-sync
messages, in the format's own units, clock, coordinates and way of marking the clip's frames.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from study.ingest.recording import EyeLinkRecording

SCREEN = (1920, 1080)


def _gaze(rec: EyeLinkRecording) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    g = rec.gaze()
    x, y = g["x_px"].to_numpy(), g["y_px"].to_numpy()
    return g["time_ms"].to_numpy(), x, y, np.isfinite(x) & np.isfinite(y)


def _frame_messages(rec: EyeLinkRecording) -> list[tuple[float, str]]:
    vframe = rec.messages[rec.messages["text"].str.startswith("!V VFRAME")]
    return list(zip(vframe["onset_ms"].tolist(), vframe["text"].tolist(), strict=True))


def write_tobii_pro_lab(rec: EyeLinkRecording, path: Path) -> Path:
    """Pro Lab's export: ms from the recording's start, both eyes, VideoStimulusStart/End at the clip's ends."""
    t, x, y, valid = _gaze(rec)
    start = rec.frame_sync["time_ms"].iloc[0]
    video = rec.frame_sync["video"].iloc[0]
    lines = [
        "Recording timestamp [ms]\tSensor\tEvent\tEvent value\tGaze point left X [DACS px]\tGaze point left Y [DACS px]"
        "\tGaze point right X [DACS px]\tGaze point right Y [DACS px]\tValidity left\tValidity right"
    ]
    t0 = t[0]
    cells = np.where(valid, [f"{v:.4f}" for v in x], ""), np.where(valid, [f"{v:.4f}" for v in y], "")
    state = np.where(valid, "Valid", "Invalid")
    end = rec.frame_sync["time_ms"].iloc[-1] + 1000 / 24  # the last frame's end
    placed = ended = False
    for k in range(len(t)):
        if not placed and t[k] >= start:
            lines.append(f"{start - t0:.3f}\t\tVideoStimulusStart\t{video}\t\t\t\t\t\t")
            placed = True
        if not ended and t[k] >= end:
            lines.append(f"{end - t0:.3f}\t\tVideoStimulusEnd\t{video}\t\t\t\t\t\t")
            ended = True
        xs, ys = cells[0][k], cells[1][k]
        lines.append(f"{t[k] - t0:.3f}\tEye Tracker\t\t\t{xs}\t{ys}\t{xs}\t{ys}\t{state[k]}\t{state[k]}")
    path.write_text("\n".join(lines) + "\n")
    return path


def write_titta(rec: EyeLinkRecording, path: Path) -> Path:
    """Titta's gaze buffer (µs, normalised display coordinates, both eyes) and its msg buffer beside it."""
    t, x, y, valid = _gaze(rec)
    frame = pd.DataFrame({"system_time_stamp": np.round(t * 1000).astype(np.int64)})
    for side in ("left", "right"):
        frame[f"{side}_gaze_point_on_display_area_x"] = np.where(valid, x / SCREEN[0], np.nan)
        frame[f"{side}_gaze_point_on_display_area_y"] = np.where(valid, y / SCREEN[1], np.nan)
        frame[f"{side}_gaze_point_valid"] = valid
    frame.to_csv(path, sep="\t", float_format="%.10f")
    messages = _frame_messages(rec)
    msg = pd.DataFrame({"system_time_stamp": [round(m * 1000) for m, _ in messages], "msg": [s for _, s in messages]})
    msg.to_csv(path.with_name(f"{path.stem}_msg{path.suffix}"), sep="\t")
    return path


def write_iohub_file(rec: EyeLinkRecording, path: Path) -> Path:
    """ioHub's MonocularEyeSampleEvent (s, centre-origin pix, status 0/2) and MessageEvent tables."""
    from _iohub_files import write_iohub

    t, x, y, valid = _gaze(rec)
    return write_iohub(
        path,
        t / 1000.0,
        left=(np.where(valid, x - SCREEN[0] / 2, np.nan), np.where(valid, SCREEN[1] / 2 - y, np.nan), np.ones(len(t))),
        status=np.where(valid, 0, 2).astype(np.uint8),
        messages=[(m / 1000.0, s) for m, s in _frame_messages(rec)],
    )


def write_pupil_export(rec: EyeLinkRecording, folder: Path) -> Path:
    """A Pupil Player export: gaze_positions.csv, the Screen surface's gaze, VFRAME annotations; s of Pupil Time."""
    t, x, y, valid = _gaze(rec)
    (folder / "surfaces").mkdir(parents=True)
    seconds = t / 1000.0
    confidence = np.where(valid, 0.97, 0.0)
    pd.DataFrame(
        {
            "gaze_timestamp": seconds,
            "world_index": (seconds * 30).astype(int),
            "confidence": confidence,
            "norm_pos_x": 0.5,
            "norm_pos_y": 0.5,
        }
    ).to_csv(folder / "gaze_positions.csv", index=False, float_format="%.10f")
    pd.DataFrame(
        {
            "world_timestamp": seconds,
            "world_index": (seconds * 30).astype(int),
            "gaze_timestamp": seconds,
            "x_norm": np.where(valid, x / SCREEN[0], 0.5),
            "y_norm": np.where(valid, 1 - y / SCREEN[1], 0.5),
            "on_surf": valid,
            "confidence": confidence,
        }
    ).to_csv(folder / "surfaces" / "gaze_positions_on_surface_Screen.csv", index=False, float_format="%.10f")
    messages = _frame_messages(rec)
    pd.DataFrame(
        {
            "index": range(len(messages)),
            "timestamp": [m / 1000.0 for m, _ in messages],
            "label": [s for _, s in messages],
            "duration": 0.0,
        }
    ).to_csv(folder / "annotations.csv", index=False, float_format="%.10f")
    return folder / "gaze_positions.csv"


def write_begaze(rec: EyeLinkRecording, path: Path) -> Path:
    """A BeGaze export: µs, the left eye's POR ((0, 0) where lost), MSG rows in time order."""
    t, x, y, valid = _gaze(rec)
    rows = [
        (tm * 1000, f"{tm * 1000:.0f}\tSMP\t1\t{xv if ok else 0:.4f}\t{yv if ok else 0:.4f}")
        for tm, xv, yv, ok in zip(t, x, y, valid, strict=True)
    ]
    rows += [(m * 1000 - 0.5, f"{m * 1000 - 0.5:.1f}\tMSG\t1\t# Message: {s}") for m, s in _frame_messages(rec)]
    rows.sort(key=lambda r: r[0])
    header = [
        "## [BeGaze]",
        "## Sample Rate:\t1000",
        "## Calibration Area:\t1920\t1080",
        "##",
        "Time\tType\tTrial\tL POR X [px]\tL POR Y [px]",
    ]
    path.write_text("\n".join(header + [r for _, r in rows]) + "\n")
    return path


def write_eye_headset(head: pd.DataFrame, path: Path, offset_deg: float = 12.0) -> Path:
    """An eye-tracked headset log whose world gaze is the head log's direction, the head turned ``offset_deg`` away.

    The head yaws ``offset_deg`` further right (level, no roll) and the eyes look ``offset_deg`` back left
    in the head, at the logged head's pitch: the gaze in the world is the original head direction.
    """
    yaw = np.radians(-offset_deg)
    pitch = np.radians(head["pitch_deg"].to_numpy())
    direction = np.column_stack([np.sin(yaw) * np.cos(pitch), -np.sin(pitch), np.cos(yaw) * np.cos(pitch)])
    pd.DataFrame(
        {
            "time_s": head["time_s"],
            "yaw_deg": head["yaw_deg"] + offset_deg,
            "pitch_deg": 0.0,
            "roll_deg": 0.0,
            "gaze_dir_x": direction[:, 0],
            "gaze_dir_y": direction[:, 1],
            "gaze_dir_z": direction[:, 2],
            "gaze_valid": 1,
        }
    ).to_csv(path, index=False, float_format="%.9f")
    return path


NEON_EPOCH_NS = 1_760_000_000_000_000_000
"""Where the written Neon recordings' clock starts (ns since 1970, October 2025): the tracker's ms are added."""


def write_neon(rec: EyeLinkRecording, folder: Path, *, clip_event: str = "CLIP_START") -> Path:
    """A Neon recording folder as the Companion writes it (Pupil Labs' "Neon: Recording format").

    ``info.json``, ``gaze ps1.raw`` (float32 x, y in the scene camera's pixels: here the EyeLink file's screen
    pixels, a scene camera framed on the screen) with ``gaze ps1.time`` (int64 ns since the epoch),
    ``worn ps1.raw`` (uint8 per gaze sample: 0 where the EyeLink eye was lost, so the sample is invalid) and
    ``event.txt`` / ``event.time`` with ``recording.begin``, ``<clip_event>`` at the first VFRAME's onset and
    ``recording.end``. Returns the ``info.json``.
    """
    t, x, y, valid = _gaze(rec)
    folder.mkdir(parents=True)
    time_ns = NEON_EPOCH_NS + np.round(t * 1e6).astype(np.int64)
    info = {
        "recording_id": "00000000-0000-4000-8000-000000000028",
        "data_format_version": "2.5",
        "app_version": "2.9.19",
        "start_time": int(time_ns[0]),
        "duration": int(time_ns[-1] - time_ns[0]),
        "module_serial_number": "123456",
        "gaze_frequency": round(rec.rate_hz),
        "gaze_mode": "binocular",
        "gaze_offset": [0.0, 0.0],
    }
    (folder / "info.json").write_text(json.dumps(info))
    point = np.column_stack([np.where(valid, x, 800.0), np.where(valid, y, 600.0)]).astype("<f4")
    point.tofile(folder / "gaze ps1.raw")
    time_ns.astype("<i8").tofile(folder / "gaze ps1.time")
    np.where(valid, 1, 0).astype("u1").tofile(folder / "worn ps1.raw")
    start = NEON_EPOCH_NS + round(rec.frame_sync["time_ms"].iloc[0] * 1e6)
    events = [("recording.begin", int(time_ns[0])), (clip_event, start), ("recording.end", int(time_ns[-1]))]
    (folder / "event.txt").write_text("".join(f"{name}\n" for name, _ in events))
    np.array([ns for _, ns in events], dtype="<i8").tofile(folder / "event.time")
    return folder / "info.json"
