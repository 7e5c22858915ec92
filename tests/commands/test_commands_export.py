"""``study export bids``: a run's recordings as BIDS 1.11, checked by the official BIDS validator."""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _bids_validator import VALIDATOR, validate

from study.cli import main
from study.commands.export import export_bids
from study.errors import StudyError
from study.ingest import read_eyelink, read_headset
from study.participants import load_qc
from study.protocol import load_protocol
from study.runner import stage_dir

from _participants_recorded import write_recorded_study


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two completed participants stages: the simulated (demo-like) and the recorded study, with exclusions."""
    root = tmp_path_factory.mktemp("export")
    recorded = load_protocol(write_recorded_study(root, exclude={"screen": "{validation: POOR}"}))
    from study.runner import run_protocol

    run_protocol(recorded, until="participants")
    return {"simulated": load_protocol(root / "simulated.yaml"), "recorded": recorded, "root": root}


@pytest.mark.skipif(not VALIDATOR.is_file(), reason="bids-validator-deno (the test extra) is not installed")
@pytest.mark.parametrize("run", ["simulated", "recorded"])
def test_the_export_passes_the_bids_validator_with_zero_errors(runs, run, tmp_path):
    export = export_bids(runs[run], tmp_path / "bids")
    report = validate(export.folder, tmp_path)
    issues = report["issues"]["issues"]
    errors = [i for i in issues if i["severity"] == "error"]
    assert errors == []
    assert report["summary"]["tasks"] == ["screen", "vr"]
    assert sorted(report["summary"]["dataTypes"]) == ["beh", "motion"]
    # The simulator names both groups P01, P02: different people, so the labels carry the experiment.
    expected = ["screenP01", "screenP02", "vrP01", "vrP02"] if run == "simulated" else ["anna", "ben", "carl", "dora"]
    assert sorted(report["summary"]["subjects"]) == expected
    warnings = [i for i in issues if i["severity"] == "warning"]
    print(f"{run}: {len(errors)} errors, {len(warnings)} warnings")


def _physio(path: Path) -> pd.DataFrame:
    with gzip.open(path, "rt") as handle:
        return pd.read_csv(handle, sep="\t", header=None, na_values="n/a", keep_default_na=False)


def test_the_files_hold_the_recordings_and_the_labels(runs, tmp_path):
    protocol = runs["recorded"]
    folder = export_bids(protocol, tmp_path / "bids").folder
    participants = stage_dir(protocol, "participants")
    beh = folder / "sub-anna" / "beh"
    physio = _physio(beh / "sub-anna_task-screen_recording-eye1_physio.tsv.gz")
    sidecar = json.loads((beh / "sub-anna_task-screen_recording-eye1_physio.json").read_text())
    recording = read_eyelink(participants / "screen" / "raw" / "anna.asc")
    assert len(physio) == len(recording.samples)
    np.testing.assert_array_equal(physio[0], recording.samples["time_ms"])
    np.testing.assert_array_equal(physio[1], recording.samples["x_px"])
    assert sidecar["Columns"] == ["timestamp", "x_coordinate", "y_coordinate", "pupil_size"]
    assert (sidecar["RecordedEye"], sidecar["SamplingFrequency"], sidecar["CalibrationType"]) == ("left", 1000.0, "HV9")
    qc = load_qc(participants, "screen").set_index("participant")
    assert sidecar["AverageCalibrationError"] == qc.loc["anna", "error_avg_left_deg"]
    events = _physio(beh / "sub-anna_task-screen_recording-eye1_physioevents.tsv.gz")
    kinds = events[2].value_counts().to_dict()
    assert kinds["fixation"] == int((recording.events["kind"] == "fixation").sum())
    assert int(events[4].notna().sum()) == len(recording.messages)  # every message, VFRAME ones included
    frames = pd.read_csv(beh / "sub-anna_task-screen_events.tsv", sep="\t", keep_default_na=False)
    labels = np.load(participants / "screen" / "labels.npy")[0]
    assert len(frames) == len(labels) and frames["frame"].tolist() == list(range(len(labels)))
    names = frames["gaze_target"].to_numpy()
    assert ((names == "n/a") == (labels < 0)).all()
    # Frame onsets: the VFRAME messages, in seconds after the recording's first sample.
    sync = recording.frame_sync
    expected = (sync["time_ms"].to_numpy()[: len(labels)] - recording.samples["time_ms"].iloc[0]) / 1000
    np.testing.assert_allclose(frames["onset"], expected, atol=1e-6)

    motion = folder / "sub-carl" / "motion"
    table = pd.read_csv(motion / "sub-carl_task-vr_tracksys-quest_motion.tsv", sep="\t", header=None)
    channels = pd.read_csv(motion / "sub-carl_task-vr_tracksys-quest_channels.tsv", sep="\t")
    head = read_headset(participants / "vr" / "raw" / "carl.csv")
    assert table.shape == (len(head), len(channels)) == (len(head), 4)
    np.testing.assert_allclose(table[1], head["yaw_deg"])
    assert channels["type"].tolist() == ["LATENCY", "ORNT", "ORNT", "ORNT"]

    people = pd.read_csv(folder / "participants.tsv", sep="\t", keep_default_na=False)
    assert people.values.tolist() == [
        ["sub-anna", 27, "F", "screen", "anna", "n/a"],
        ["sub-ben", 31, "M", "screen", "ben", "validation"],
        ["sub-carl", 24, "M", "vr", "carl", "n/a"],
        ["sub-dora", 23, "F", "vr", "dora", "n/a"],
    ]
    description = json.loads((folder / "dataset_description.json").read_text())
    assert description["BIDSVersion"] == "1.11.0" and description["DatasetType"] == "raw"
    assert "task-screen" in (folder / "README").read_text()


def test_the_export_refuses_a_folder_it_did_not_write_and_replaces_its_own(runs, tmp_path, capsys):
    protocol = runs["recorded"]
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "thesis.txt").write_text("mine")
    assert main(["export", "bids", str(protocol.source), str(mine)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"study: error: {mine}: holds files that study export bids did not write (thesis.txt)")
    assert len(err.splitlines()) == 1
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.txt"]
    out = tmp_path / "bids"
    assert main(["export", "bids", str(protocol.source), str(out)]) == 0
    assert main(["export", "bids", str(protocol.source), str(out)]) == 0  # an earlier export is replaced
    assert (out / "sub-anna").is_dir()


def test_a_run_without_participants_output_is_a_one_line_error(runs, tmp_path, capsys):
    path = write_recorded_study(runs["root"], name="never_run")
    shutil.rmtree(runs["root"] / "runs" / "never_run", ignore_errors=True)
    assert main(["export", "bids", str(path), str(tmp_path / "bids")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "stage participants has not completed, so there is nothing to export" in err
    assert "--until participants" in err
    assert not (tmp_path / "bids").exists()
    with pytest.raises(StudyError, match="has not completed"):
        export_bids(load_protocol(path), tmp_path / "bids")


@pytest.mark.slow
@pytest.mark.skipif(not VALIDATOR.is_file(), reason="bids-validator-deno (the test extra) is not installed")
def test_the_demo_protocols_export_passes_the_validator(repo_root, tmp_path):
    # The demo protocol itself (4 + 4 simulated participants), run up to its participants stage.
    from study.runner import run_protocol

    (tmp_path / "p").mkdir()
    shutil.copyfile(repo_root / "protocols" / "demo.yaml", tmp_path / "p" / "demo.yaml")
    protocol = load_protocol(tmp_path / "p" / "demo.yaml")
    run_protocol(protocol, until="participants")
    report = validate(export_bids(protocol, tmp_path / "bids").folder, tmp_path)
    assert [i for i in report["issues"]["issues"] if i["severity"] == "error"] == []
    assert len(report["summary"]["subjects"]) == 8


def test_a_binocular_recording_gives_one_physio_file_per_eye(tmp_path):
    from study.bids.records import Recording
    from study.bids.screen import write_screen_subject
    from study.ingest.config import ScreenIngestConfig
    from study.schedule import ScreenScheduleConfig, build_schedule

    source = Path(__file__).parents[1] / "ingest" / "fixtures" / "eyelink" / "eyelink_binocular_example.asc"
    schedule = build_schedule("screen", ScreenScheduleConfig(scenarios_by_people={2: 2}), 1)
    write_screen_subject(
        tmp_path, Recording("b1", source, np.full(schedule.n_frames, -1)), schedule, ScreenIngestConfig()
    )
    recording = read_eyelink(source)
    beh = tmp_path / "sub-b1" / "beh"
    for number, eye, error in ((1, "left", 0.41), (2, "right", 0.31)):
        stem = beh / f"sub-b1_task-screen_recording-eye{number}"
        sidecar = json.loads(stem.with_name(stem.name + "_physio.json").read_text())
        assert (sidecar["RecordedEye"], sidecar["AverageCalibrationError"]) == (eye, error)
        assert "EyeLink Portable Duo" in sidecar["ManufacturersModelName"]
        physio = _physio(stem.with_name(stem.name + "_physio.tsv.gz"))
        assert len(physio) == len(recording.samples) == 368
        np.testing.assert_array_equal(physio[1], recording.samples[f"x_{eye}_px"])
        np.testing.assert_array_equal(physio[3], recording.samples[f"pupil_{eye}"])
        events = _physio(stem.with_name(stem.name + "_physioevents.tsv.gz"))
        mine = recording.events[recording.events["eye"] == eye[0].upper()]
        assert (events[2] == "fixation").sum() == (mine["kind"] == "fixation").sum()
    # The file has no frame messages: no frame has an onset, so the events table is empty but for its header.
    assert (beh / "sub-b1_task-screen_events.tsv").read_text().splitlines() == [
        "onset\tduration\ttrial_type\tframe\tsituation\tgaze_target"
    ]


def test_frame_onsets_come_from_the_sync_messages_and_fill_the_frames_between():
    from types import SimpleNamespace

    from study.bids.screen import frame_onsets_s
    from study.ingest.config import ScreenIngestConfig

    # Frames 1, 2, 4, 5 (numbered from 1) have messages; frame 3 lies halfway; the sixth has none after it.
    sync = pd.DataFrame({"frame": [1, 2, 4, 5], "time_ms": [1000.0, 1042.0, 1126.0, 1167.0], "video": "a.mp4"})
    onsets = frame_onsets_s(SimpleNamespace(frame_sync=sync), SimpleNamespace(n_frames=6), ScreenIngestConfig(), 990)
    np.testing.assert_allclose(onsets, [0.010, 0.052, 0.094, 0.136, 0.177, np.nan])


def test_a_recording_of_href_samples_is_refused_naming_the_file(tmp_path):
    from study.bids.records import Recording
    from study.bids.screen import write_screen_subject
    from study.errors import DataError
    from study.ingest.config import ScreenIngestConfig
    from study.schedule import ScreenScheduleConfig, build_schedule

    source = Path(__file__).parents[1] / "ingest" / "fixtures" / "eyelink" / "forms" / "href_samples.asc"
    schedule = build_schedule("screen", ScreenScheduleConfig(scenarios_by_people={2: 2}), 1)
    with pytest.raises(DataError, match=r"href_samples\.asc: samples are HREF, not GAZE"):
        recording = Recording("h", source, np.full(schedule.n_frames, -1))
        write_screen_subject(tmp_path, recording, schedule, ScreenIngestConfig())
    assert not (tmp_path / "sub-h").exists()
