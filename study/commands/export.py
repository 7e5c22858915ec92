"""``study export bids PROTOCOL OUT``: a run's recordings as a BIDS 1.11 dataset.

The screen experiment's eye-tracker recordings become BEP020 eye-tracking
physio files (``sub-<label>/beh/sub-<label>_task-screen_recording-eye<n>_physio.tsv.gz``
with ``_physio.json``, and ``_physioevents.tsv.gz`` with the tracker's
fixations, saccades, blinks and messages) beside an ``_events.tsv`` of the
stimulus frames; the VR experiment's head orientation becomes Motion-BIDS
(``sub-<label>/motion/sub-<label>_task-vr_tracksys-quest_motion.tsv`` with
``_channels.tsv``, ``_motion.json`` and an ``_events.tsv`` of the 0.04 s time
steps). ``dataset_description.json``, ``participants.tsv`` (age, sex, group,
the declared exclusion) and ``README`` complete it. The layout is documented
in docs/bids.md.

Every recording is read from the participants stage's ``raw/`` folder through
:mod:`study.ingest`, as the stage read it; the labels are the stage's.
"""

from __future__ import annotations

import gzip
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study import __version__
from study._files import atomic_dir, check_output_dir
from study._manifest import read_manifest
from study.errors import DataError, StudyError
from study.protocol import Protocol
from study.runner import stage_dir

__all__ = ["BIDS_VERSION", "BidsExport", "export_bids"]

BIDS_VERSION = "1.11.0"
"""The BIDS version the export follows (eye-tracking, BEP020, joined BIDS in 1.10; motion in 1.9)."""

WRITER = "study export bids"
TASKS = {"screen": "screen", "vr": "vr"}
"""The BIDS task label of each experiment."""
TRACKING_SYSTEM = "quest"
"""The Motion-BIDS ``tracksys`` label of the VR headset."""


@dataclass(frozen=True)
class BidsExport:
    """What :func:`export_bids` wrote: the folder and the subjects per experiment."""

    folder: Path
    subjects: dict[str, list[str]]

    @property
    def summary(self) -> str:
        parts = [f"{len(labels)} {experiment}" for experiment, labels in self.subjects.items()]
        return f"{self.folder}: BIDS {BIDS_VERSION} dataset, subjects: {', '.join(parts)}"


def _json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


def _tsv_text(table: pd.DataFrame, *, header: bool) -> str:
    buffer = io.StringIO()
    table.to_csv(buffer, sep="\t", index=False, header=header, na_rep="n/a", lineterminator="\n")
    return buffer.getvalue()


def _tsv(path: Path, table: pd.DataFrame) -> None:
    path.write_text(_tsv_text(table, header=True), encoding="utf-8")


def _tsv_gz(path: Path, table: pd.DataFrame) -> None:
    # No header (BIDS: the sidecar's Columns name them); mtime 0 so that one run gives the same bytes.
    with open(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as packed:
        packed.write(_tsv_text(table, header=False).encode("utf-8"))


def _completed(protocol: Protocol, stage: str) -> Path:
    folder = stage_dir(protocol, stage)
    if read_manifest(folder) is None:
        raise StudyError(
            f"protocol {protocol.name}: stage {stage} has not completed, so there is nothing to export; run "
            f"`study run {protocol.source or protocol.name} --until participants` first"
        )
    return folder


def subject_labels(ids: dict[str, list[str]]) -> dict[str, dict[str, str]]:
    """BIDS subject labels (letters and digits) of each experiment's participant ids.

    An id loses every character that is not a letter or a digit; when the same
    label would stand for participants of both experiments (the simulator
    names both groups P01, P02, ...), every label is prefixed with its
    experiment, as the groups are different people.

    Raises
    ------
    StudyError
        If two ids of one experiment give the same label.

    Examples
    --------
    >>> subject_labels({"screen": ["P01", "P02"], "vr": ["P01"]})
    {'screen': {'P01': 'screenP01', 'P02': 'screenP02'}, 'vr': {'P01': 'vrP01'}}
    >>> subject_labels({"screen": ["anna_1"], "vr": ["ben"]})
    {'screen': {'anna_1': 'anna1'}, 'vr': {'ben': 'ben'}}
    """
    plain = {e: {i: re.sub(r"[^A-Za-z0-9]", "", i) for i in people} for e, people in ids.items()}
    for experiment, labels in plain.items():
        seen: dict[str, str] = {}
        for person, label in labels.items():
            if not label or label in seen:
                other = f" and {seen[label]!r}" if label in seen else ""
                raise StudyError(
                    f"{experiment}: participant ids {person!r}{other} give no distinct BIDS subject label "
                    "(letters and digits only); rename one in the protocol"
                )
            seen[label] = person
    everyone = [label for labels in plain.values() for label in labels.values()]
    if len(set(everyone)) == len(everyone):
        return plain
    return {e: {i: f"{e}{label}" for i, label in labels.items()} for e, labels in plain.items()}


def export_bids(protocol: Protocol, out: str | Path, *, force: bool = False) -> BidsExport:
    """Write the run's recordings as a BIDS dataset in ``out``.

    Parameters
    ----------
    protocol : Protocol
        Its run must have completed the schedule and participants stages.
    out : path
        A new or empty folder, or an earlier export of this command (replaced).
    force : bool
        Replace a folder with other content.

    Returns
    -------
    BidsExport

    Raises
    ------
    StudyError
        One line: the run has no participants stage output, ``out`` holds files
        this command did not write, or a recording cannot be read.
    """
    from study.participants.files import load_labels, load_participants
    from study.schedule.files import load_schedules

    target = check_output_dir(Path(out), WRITER, force=force)
    participants = _completed(protocol, "participants")
    schedules = load_schedules(_completed(protocol, "schedule"))
    experiments = [name for name, _ in protocol.experiments.items()]
    tables = {name: load_participants(participants, name) for name in experiments}
    labels = subject_labels({name: table["id"].tolist() for name, table in tables.items()})
    with atomic_dir(target, marker=WRITER) as folder:
        rows = []
        for name in experiments:
            experiment = getattr(protocol.experiments, name)
            schedule = schedules[name]
            frame_labels, _ = load_labels(participants, name, analysed=False)
            for k, person in enumerate(tables[name].itertuples(index=False)):
                subject = labels[name][person.id]
                raw = participants / name / person.file
                if name == "screen":
                    _screen_subject(folder, subject, raw, schedule, experiment.ingest, frame_labels[k])
                else:
                    _vr_subject(folder, subject, raw, schedule, float(person.onset_s), frame_labels[k])
                rows.append(_participant_row(subject, person, name))
        _participants_files(folder, pd.DataFrame(rows))
        _dataset_files(folder, protocol, experiments)
        (folder / ".bidsignore").write_text(".study-output\n", encoding="utf-8")
    return BidsExport(target, {name: list(labels[name].values()) for name in experiments})


def _participant_row(subject: str, person: Any, experiment: str) -> dict[str, Any]:
    sex = {"m": "M", "f": "F"}.get(str(person.sex or "").strip().lower(), "n/a")
    age = float(person.age_y) if pd.notna(person.age_y) else np.nan
    excluded = str(getattr(person, "excluded", "") or "").strip()
    return {
        "participant_id": f"sub-{subject}",
        "age": age,
        "sex": sex,
        "group": experiment,
        "source_id": person.id,
        "excluded": excluded or "n/a",
    }


def _participants_files(folder: Path, table: pd.DataFrame) -> None:
    _tsv(folder / "participants.tsv", table)
    _json(
        folder / "participants.json",
        {
            "age": {"Description": "Age of the participant.", "Units": "year"},
            "sex": {
                "Description": "Sex of the participant, as the protocol records it.",
                "Levels": {"M": "male", "F": "female"},
            },
            "group": {
                "Description": "The experiment the participant took part in (the paper's two separate groups).",
                "Levels": {"screen": "watched the 2D animation on a screen", "vr": "watched the 3D animation in VR"},
            },
            "source_id": {"Description": "The participant's id in the study protocol."},
            "excluded": {
                "Description": "The declared exclusion rule (the protocol's experiments.<e>.ingest.exclude) that left "
                "the participant out of the analysis; n/a: analysed. Their recordings are exported all the same."
            },
        },
    )


def _dataset_files(folder: Path, protocol: Protocol, experiments: list[str]) -> None:
    _json(
        folder / "dataset_description.json",
        {
            "Name": protocol.description or f"study protocol {protocol.name}",
            "BIDSVersion": BIDS_VERSION,
            "DatasetType": "raw",
            "GeneratedBy": [
                {
                    "Name": "study",
                    "Version": __version__,
                    "Description": f"study export bids of protocol {protocol.name} (seed {protocol.seed})",
                }
            ],
        },
    )
    described = {
        "screen": "task-screen: participants watched a 2D animation of people around a robot on a screen while an "
        "EyeLink eye tracker recorded their gaze (beh/*_physio.tsv.gz, BEP020 eye-tracking; the stimulus frames "
        "in *_events.tsv).",
        "vr": "task-vr: participants watched the 3D animation in a VR headset, which logged their head "
        "orientation (motion/*_motion.tsv, Motion-BIDS; the 0.04 s time steps in *_events.tsv).",
    }
    lines = [
        f"# {protocol.description or protocol.name}",
        "",
        f"Recordings of the gaze study `{protocol.name}`, exported by study {__version__} "
        f"(`study export bids`) in BIDS {BIDS_VERSION}.",
        "",
        *(f"- {described[name]}" for name in experiments),
        "",
        "participants.tsv lists every recorded participant; `excluded` names the declared exclusion rule "
        "that left one out of the analysis. Each events file's `gaze_target` column is the target the "
        "participant looked at on that frame or step, as the study's labelling found it (n/a: no gaze or "
        "on nothing).",
        "",
    ]
    (folder / "README").write_text("\n".join(lines), encoding="utf-8")


# ---------------------------------------------------------------- screen: BEP020 eye tracking


def _eye_columns(recording: Any, letter: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, y, pupil of one eye as the file has them (no blink masking), and which samples recorded it."""
    samples = recording.samples
    n = len(samples)
    x, y, pupil = (np.full(n, np.nan) for _ in range(3))
    recorded = np.zeros(n, dtype=bool)
    block = samples["block"].to_numpy()
    side = {"L": "left", "R": "right"}[letter]
    for b, eyes in zip(recording.blocks["block"], recording.blocks["eyes"], strict=True):
        if eyes == "LR":
            columns = (f"x_{side}_px", f"y_{side}_px", f"pupil_{side}")
        elif eyes == letter or (eyes == "" and letter == "L"):
            columns = ("x_px", "y_px", "pupil")
        else:
            continue
        if columns[0] not in samples:
            continue
        rows = block == b
        for array, column in zip((x, y, pupil), columns, strict=True):
            if column in samples:
                array[rows] = samples[column].to_numpy(np.float64)[rows]
        recorded |= rows
    return x, y, pupil, recorded


def _last_validation(recording: Any, letter: str) -> pd.Series | None:
    calibrations = recording.calibrations
    if len(calibrations) == 0:
        return None
    mine = calibrations[
        (calibrations["kind"] == "validation") & (calibrations["eye"].astype(str).str[:1].str.upper() == letter)
    ]
    return mine.iloc[-1] if len(mine) else None


def _physio_sidecar(recording: Any, letter: str, reader: str, rate_hz: float, pupil_type: str) -> dict[str, Any]:
    eye = {"L": "left", "R": "right"}[letter] if reader == "eyelink" else "cyclopean"
    sidecar: dict[str, Any] = {
        "TaskName": TASKS["screen"],
        "Columns": ["timestamp", "x_coordinate", "y_coordinate", "pupil_size"],
        "SamplingFrequency": rate_hz,
        "StartTime": 0,
        "PhysioType": "eyetrack",
        "RecordedEye": eye,
        "SampleCoordinateSystem": "gaze-on-screen",
    }
    if reader == "eyelink":
        tracker = str(recording.header.get("TRACKER", "") or "")
        sidecar["Manufacturer"] = "SR-Research"
        if tracker:
            sidecar["ManufacturersModelName"] = tracker
        if recording.header.get("SERIAL NUMBER"):
            sidecar["DeviceSerialNumber"] = str(recording.header["SERIAL NUMBER"])
        calibrations = recording.calibrations
        if len(calibrations):
            mine = calibrations[calibrations["eye"].astype(str).str[:1].str.upper() == letter]
            done = mine[mine["kind"] == "calibration"]
            sidecar["CalibrationCount"] = len(done)
            if len(done) and str(done["points"].iloc[-1]):
                sidecar["CalibrationType"] = str(done["points"].iloc[-1])
            if len(done) and str(done["model"].iloc[-1]):
                sidecar["EyeTrackingMethod"] = str(done["model"].iloc[-1])
        last = _last_validation(recording, letter)
        if last is not None:
            if np.isfinite(last.get("error_avg_deg", np.nan)):
                sidecar["AverageCalibrationError"] = float(last["error_avg_deg"])
            if np.isfinite(last.get("error_max_deg", np.nan)):
                sidecar["MaximalCalibrationError"] = float(last["error_max_deg"])
    sidecar.update(
        {
            "timestamp": {
                "Description": "The tracker's time stamp of the sample (EyeLink: milliseconds since the tracker "
                "started; the plain gaze CSV: its time_ms).",
                "Units": "ms",
                "Origin": "System startup",
            },
            "x_coordinate": {
                "LongName": "Gaze position (x)",
                "Description": "Gaze position x-coordinate of the recorded eye on the screen (origin top left).",
                "Units": "pixel",
            },
            "y_coordinate": {
                "LongName": "Gaze position (y)",
                "Description": "Gaze position y-coordinate of the recorded eye on the screen (origin top left).",
                "Units": "pixel",
            },
            "pupil_size": {
                "Description": f"Pupil {pupil_type} of the recorded eye as the eye tracker measured it, in "
                "arbitrary units (0 during a blink).",
                "Units": "arbitrary",
            },
        }
    )
    return sidecar


def _physio_events(recording: Any, letter: str) -> pd.DataFrame:
    """The eye's fixations, saccades and blinks (onset in the tracker's ms, duration in s) and every message."""
    events = recording.events
    mine = events[(events["eye"].astype(str) == letter) | (events["eye"].astype(str) == "")] if len(events) else events
    kinds = pd.DataFrame(
        {
            "onset": mine["start_ms"].to_numpy(np.float64) if len(mine) else np.empty(0),
            "duration": mine["duration_ms"].to_numpy(np.float64) / 1000.0 if len(mine) else np.empty(0),
            "trial_type": mine["kind"].astype(str).to_numpy() if len(mine) else np.empty(0, object),
            "blink": (mine["kind"].astype(str) == "blink").astype(int).to_numpy() if len(mine) else np.empty(0),
            "message": np.full(len(mine), np.nan, dtype=object),
        }
    )
    messages = recording.messages
    texts = messages["text"].astype(str).str.replace(r"[\t\r\n]+", " ", regex=True) if len(messages) else []
    logged = pd.DataFrame(
        {
            "onset": messages["time_ms"].to_numpy(np.float64) if len(messages) else np.empty(0),
            "duration": np.nan,
            "trial_type": np.nan,
            "blink": np.nan,
            "message": np.asarray(texts, dtype=object),
        }
    )
    table = pd.concat([kinds, logged], ignore_index=True)
    table = table[np.isfinite(table["onset"].to_numpy(np.float64))]
    table["blink"] = table["blink"].astype("Int64")
    return table.sort_values("onset", kind="stable").reset_index(drop=True)


_PHYSIO_EVENTS_SIDECAR = {
    "TaskName": TASKS["screen"],
    "Columns": ["onset", "duration", "trial_type", "blink", "message"],
    "Description": "Events the eye tracker's own model detected (fixations, saccades, blinks) and the messages "
    "it logged, among them the video frame messages (!V VFRAME) the stimulus sent.",
    "OnsetSource": "timestamp",
    "duration": {"Description": "Duration of the detected event.", "Units": "s"},
    "trial_type": {
        "Description": "Event type as identified by the eye tracker's model.",
        "Levels": {"fixation": "a fixation", "saccade": "a saccade", "blink": "a blink"},
    },
    "blink": {
        "Description": "Gives the status of the eye during the event.",
        "Levels": {"0": "the eye was open", "1": "the eye was closed"},
    },
    "message": {"Description": "String messages logged by the eye tracker."},
}


def _screen_subject(
    folder: Path, subject: str, raw: Path, schedule: Any, ingest_config: Any, frame_labels: np.ndarray
) -> None:
    from study import ingest
    from study.participants.ingestion import screen_reader

    reader = screen_reader(raw)
    if reader == "eyelink":
        recording = ingest.read_eyelink(raw, frame_pattern=ingest_config.frame_pattern)
    else:
        recording = ingest.read_gaze_csv(raw, frame_pattern=ingest_config.frame_pattern)
    blocks = recording.blocks
    if "sample_type" in blocks:
        other = sorted({str(t) for t in blocks["sample_type"] if str(t) not in ("GAZE", "", "nan")})
        if other:
            raise DataError(
                f"{raw}: samples are {', '.join(other)}, not GAZE; the BIDS export writes gaze-on-screen "
                "coordinates only (convert the EDF with gaze samples)"
            )
    beh = folder / f"sub-{subject}" / "beh"
    beh.mkdir(parents=True)
    stem = f"sub-{subject}_task-{TASKS['screen']}"
    time_ms = recording.samples["time_ms"].to_numpy(np.float64)
    rate_hz = float(recording.rate_hz)
    pupil_type = str(blocks["pupil_type"].iloc[0]).lower() if "pupil_type" in blocks and len(blocks) else "area"
    pupil_type = pupil_type if pupil_type in ("area", "diameter") else "area"
    eyes = [e for e in "LR" if any(e in str(b) for b in blocks["eyes"])] or ["L"]
    for number, letter in enumerate(eyes, start=1):
        x, y, pupil, recorded = _eye_columns(recording, letter)
        table = pd.DataFrame({"timestamp": time_ms, "x_coordinate": x, "y_coordinate": y, "pupil_size": pupil}).loc[
            recorded
        ]
        name = f"{stem}_recording-eye{number}"
        _tsv_gz(beh / f"{name}_physio.tsv.gz", table)
        _json(beh / f"{name}_physio.json", _physio_sidecar(recording, letter, reader, rate_hz, pupil_type))
        _tsv_gz(beh / f"{name}_physioevents.tsv.gz", _physio_events(recording, letter))
        _json(beh / f"{name}_physioevents.json", _PHYSIO_EVENTS_SIDECAR)
    _events_files(
        beh / f"{stem}_events",
        _frame_onsets_s(recording, schedule, ingest_config, time_ms[0] if len(time_ms) else 0.0),
        schedule,
        frame_labels,
        "video_frame",
        _screen_events_sidecar(ingest_config),
    )


def _frame_onsets_s(recording: Any, schedule: Any, ingest_config: Any, zero_ms: float) -> np.ndarray:
    """Each stimulus frame's onset in seconds after the recording's first sample.

    From the frame-sync messages; a frame without one between two that have one is interpolated,
    one before the first or after the last message is NaN (and left out of the events file).
    """
    sync = recording.frame_sync
    if ingest_config.video is not None and len(sync):
        sync = sync[sync["video"] == ingest_config.video]
    onsets = np.full(schedule.n_frames, np.nan)
    if len(sync):
        frame = sync["frame"].to_numpy(np.int64) - ingest_config.first_frame
        ok = (frame >= 0) & (frame < schedule.n_frames)
        # A frame shown twice (a repeated message) starts at its first message.
        first = pd.Series(sync["time_ms"].to_numpy(np.float64)[ok]).groupby(frame[ok]).min()
        onsets[first.index.to_numpy()] = (first.to_numpy() - zero_ms) / 1000.0
        # A frame without its own message lies between its neighbours' (as the framing places it).
        known = np.flatnonzero(np.isfinite(onsets))
        if len(known) > 1:
            inside = np.arange(known[0], known[-1] + 1)
            onsets[inside] = np.interp(inside, known, onsets[known])
    return onsets


def _screen_events_sidecar(ingest_config: Any) -> dict[str, Any]:
    width, height = ingest_config.screen_size_m
    return {
        "TaskName": TASKS["screen"],
        "TaskDescription": "Free viewing of a 2D animation of people interacting around a robot.",
        "StimulusPresentation": {
            "ScreenDistance": ingest_config.screen_distance_m,
            "ScreenOrigin": ["top", "left"],
            "ScreenResolution": [ingest_config.screen_width_px, ingest_config.screen_height_px],
            "ScreenSize": [width, height],
        },
    }


def _events_files(
    stem: Path,
    onset_s: np.ndarray,
    schedule: Any,
    frame_labels: np.ndarray,
    kind: str,
    sidecar: dict[str, Any],
) -> None:
    names = np.array([*schedule.target_names, "n/a"], dtype=object)
    labels = np.asarray(frame_labels, dtype=np.int64)
    table = pd.DataFrame(
        {
            "onset": np.round(onset_s, 6),
            "duration": round(1.0 / schedule.rate_hz, 6),
            "trial_type": kind,
            "frame": np.arange(schedule.n_frames),
            "situation": np.asarray(schedule.situation, dtype=np.int64),
            "gaze_target": names[np.where(labels >= 0, labels, len(names) - 1)],
        }
    )
    table = table[np.isfinite(table["onset"].to_numpy(np.float64))]
    _tsv(stem.with_name(stem.name + ".tsv"), table)
    unit = "frame" if kind == "video_frame" else "time step"
    _json(
        stem.with_name(stem.name + ".json"),
        {
            **sidecar,
            "trial_type": {"Levels": {kind: f"one {unit} of the stimulus ({schedule.rate_hz:g} per second)"}},
            "frame": {"Description": f"The stimulus {unit}, counted from 0 (the study's schedule)."},
            "situation": {"Description": "The social situation of the stimulus the frame belongs to."},
            "gaze_target": {
                "Description": f"The target the participant looked at on this {unit}, as the study labelled it; "
                "n/a: no gaze, or gaze on no target.",
                "Levels": {name: name for name in schedule.target_names},
            },
        },
    )


# ---------------------------------------------------------------- VR: Motion-BIDS head orientation

_CHANNELS = pd.DataFrame(
    {
        "name": ["latency", "head_yaw", "head_pitch", "head_roll"],
        "component": ["n/a", "y", "x", "z"],
        "type": ["LATENCY", "ORNT", "ORNT", "ORNT"],
        "tracked_point": ["Head", "Head", "Head", "Head"],
        "units": ["s", "deg", "deg", "deg"],
        "reference_frame": ["n/a", "unity", "unity", "unity"],
    }
)

_CHANNELS_SIDECAR = {
    "reference_frame": {
        "Levels": {
            "unity": {
                "Description": "Unity's world frame, as the headset logged transform.eulerAngles: x right, y up, "
                "z forward (left-handed); yaw about y (positive turns the head right), pitch about x "
                "(positive looks down), roll about z; angles wrapped to [-180, 180).",
                "SpatialAxes": "RSA",
                "RotationOrder": "ZXY",
                "RotationRule": "left-hand",
            }
        }
    }
}


def _vr_subject(folder: Path, subject: str, raw: Path, schedule: Any, onset_s: float, frame_labels: np.ndarray) -> None:
    from study import ingest

    samples = ingest.read_headset(raw)
    motion = folder / f"sub-{subject}" / "motion"
    motion.mkdir(parents=True)
    stem = f"sub-{subject}_task-{TASKS['vr']}_tracksys-{TRACKING_SYSTEM}"
    time_s = samples["time_s"].to_numpy(np.float64)
    start = float(time_s[0])
    table = pd.DataFrame(
        {
            "latency": np.round(time_s - start, 6),
            # (Rounded to the microdegree: the wrapping leaves binary noise in the last digits.)
            "head_yaw": np.round(samples["yaw_deg"].to_numpy(np.float64), 6),
            "head_pitch": np.round(samples["pitch_deg"].to_numpy(np.float64), 6),
            "head_roll": np.round(samples["roll_deg"].to_numpy(np.float64), 6),
        }
    )
    (motion / f"{stem}_motion.tsv").write_text(_tsv_text(table, header=False), encoding="utf-8")
    _tsv(motion / f"{stem}_channels.tsv", _CHANNELS)
    _json(motion / f"{stem}_channels.json", _CHANNELS_SIDECAR)
    duration = float(time_s[-1] - start)
    interval = np.diff(time_s)
    _json(
        motion / f"{stem}_motion.json",
        {
            "TaskName": TASKS["vr"],
            "TaskDescription": "Free viewing of a 3D animation of people interacting around a robot in VR; "
            "participants turned their heads to look (the headset has no eye tracker).",
            "SamplingFrequency": round(1.0 / float(np.median(interval)), 3) if len(interval) else "n/a",
            "SamplingFrequencyEffective": round((len(time_s) - 1) / duration, 6) if duration > 0 else "n/a",
            "Manufacturer": "Oculus",
            "ManufacturersModelName": "Quest 1",
            "TrackingSystemName": "Oculus Quest 1 headset",
            "RecordingDuration": round(duration, 6),
            "MotionChannelCount": 4,
            "ORNTChannelCount": 3,
            "LATENCYChannelCount": 1,
            **dict.fromkeys(
                (f"{kind}ChannelCount" for kind in ("ACCEL", "ANGACCEL", "GYRO", "JNTANG", "MAGN", "POS", "VEL")), 0
            ),
            "MiscChannelCount": 0,
            "TrackedPointsCount": 1,
            "MissingValues": "n/a",
        },
    )
    steps = onset_s + np.arange(schedule.n_frames) / schedule.rate_hz - start
    _events_files(
        motion / f"sub-{subject}_task-{TASKS['vr']}_events",
        steps,
        schedule,
        frame_labels,
        "time_step",
        {"TaskName": TASKS["vr"]},
    )
