"""Recorded participants: calibration quality in qc.csv, declared exclusions, imported AOIs, the gaze CSV."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from study.dataset.windows import load_datasets
from study.errors import DataError, StudyError
from study.ingest import read_eyelink
from study.ingest.config import ScreenIngestConfig, VRExcludeConfig
from study.participants import ingest_screen, load_labels, load_qc, target_tracks
from study.participants.ingestion import screen_reader
from study.participants.qc import exclusion
from study.participants.targets import imported_tracks
from study.protocol import load_protocol
from study.runner import run_protocol, stage_dir
from study.schedule.files import load_schedules

from _participants_recorded import write_recorded_study

RULES = {"screen": "{validation: POOR, max_error_deg: 1.5, min_kept_share: 0.6}", "vr": "{min_kept_share: 0.6}"}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The recorded study's folder (recordings written once for the module)."""
    root = tmp_path_factory.mktemp("recorded")
    write_recorded_study(root, name="plain")
    return root


def _participants(root, name, **kwargs):
    protocol = load_protocol(write_recorded_study(root, name=name, **kwargs))
    reports = run_protocol(protocol, until="participants")
    return protocol, stage_dir(protocol, "participants"), reports[-1].summary


@pytest.fixture(scope="module")
def excluded(study):
    """The participants stage of the recorded study under the issue's three rules."""
    return _participants(study, "excluding", exclude=RULES)


def test_qc_carries_each_eyes_last_validation_and_drift_corrections(excluded):
    _, folder, _ = excluded
    qc = load_qc(folder, "screen").set_index("participant")
    ben, anna = qc.loc["ben"], qc.loc["anna"]
    # ben's file: "POOR ERROR 2.31 avg. 3.12 max OFFSET 2.05 deg. 60.2,-51.0 pix." (the helper's line).
    assert ben["validation_left"] == "POOR"
    assert (ben["error_avg_left_deg"], ben["error_max_left_deg"]) == (2.31, 3.12)
    assert (ben["offset_left_deg"], ben["offset_x_left_px"], ben["offset_y_left_px"]) == (2.05, 60.2, -51.0)
    assert (ben["calibrations_left"], ben["validations_left"], ben["drift_corrections_left"]) == (1, 1, 0)
    assert np.isnan(ben["drift_mean_left_deg"])
    # anna's: the simulator's GOOD validation and two drift checks of 0.20 and 0.40 deg.
    assert anna["validation_left"] == "GOOD"
    assert (anna["drift_corrections_left"], anna["drift_mean_left_deg"], anna["drift_max_left_deg"]) == (2, 0.3, 0.4)
    assert anna["calibration_type"] == "HV9 P-CR" and anna["tracking_mode"] == "head-stabilised"
    assert "EyeLink 1000 Plus" in anna["tracker"] and anna["rate_hz"] == 1000.0
    assert not any(c.endswith("_right") or "_right_" in c for c in qc.columns)  # nobody recorded the right eye
    # The headset has no calibration: no calibration columns at all.
    vr = load_qc(folder, "vr")
    assert not [c for c in vr.columns if "validation" in c or "calibration" in c or "drift" in c]


def test_the_poor_validation_excludes_one_participant_and_the_dataset_never_sees_them(excluded):
    protocol, folder, summary = excluded
    qc = load_qc(folder, "screen").set_index("participant")
    assert qc.loc["ben", "excluded"] == "validation"
    assert qc.loc["ben", "exclusion_reason"] == "left eye's last validation POOR"
    assert pd.isna(qc.loc["anna", "excluded"])  # analysed: empty
    assert qc.loc["anna", "kept_share"] >= 0.6  # so min_kept_share keeps anna
    people = pd.read_csv(folder / "screen" / "participants.csv", keep_default_na=False)
    assert people[["id", "excluded"]].values.tolist() == [["anna", ""], ["ben", "validation"]]
    assert summary.startswith("screen: 2 recorded participants, 1 excluded (validation 1), 1 analysed, ")
    assert "vr: 2 recorded participants, 0 excluded, 2 analysed, " in summary
    # labels.npy keeps both rows; what later stages load is anna's alone.
    everyone, ids = load_labels(folder, "screen", analysed=False)
    analysed, analysed_ids = load_labels(folder, "screen")
    assert ids == ["anna", "ben"] and analysed_ids == ["anna"]
    np.testing.assert_array_equal(analysed, everyone[:1])
    run_protocol(protocol, until="dataset")
    dataset = load_datasets(stage_dir(protocol, "dataset"))[("screen", 12)]
    assert dataset.participant_ids == ("anna",)
    # One sample per kept frame of anna's that follows a whole window (frames 12 on; counted from her labels).
    assert dataset.n_samples == int((analysed[0, 12:] >= 0).sum())


def test_the_worst_point_rule_alone_names_its_limit(study):
    _, folder, summary = _participants(study, "worst", exclude={"screen": "{max_error_deg: 1.5}"})
    qc = load_qc(folder, "screen").set_index("participant")
    assert qc.loc["ben", "excluded"] == "max_error_deg"
    assert qc.loc["ben", "exclusion_reason"] == "left eye's last validation: worst point error 3.12 deg > 1.5"
    assert "1 excluded (max_error_deg 1)" in summary


def test_rules_that_exclude_everyone_stop_the_stage(study):
    with pytest.raises(DataError, match=r"screen: the declared exclusions .* leave no participant to analyse"):
        _participants(study, "nobody", experiments=("screen",), exclude={"screen": "{min_kept_share: 1.0}"})


@pytest.mark.parametrize(
    ("experiment", "rules", "match"),
    [
        ("vr", "{validation: POOR}", "validation"),  # the headset has no calibration to judge
        ("screen", "{validation: BAD}", "FAIR"),
        (
            "screen",
            "{min_kept_share: 1.5}",
            r"bad_rules\.yaml:\d+: experiments\.screen\.ingest\.exclude\.min_kept_share",
        ),
        ("screen", "{max_error_deg: 0}", "max_error_deg: must be a positive number"),
    ],
)
def test_bad_exclusion_rules_are_protocol_errors(study, experiment, rules, match):
    path = write_recorded_study(study, experiments=(experiment,), exclude={experiment: rules}, name="bad_rules")
    with pytest.raises(StudyError, match=match):
        load_protocol(path)


def test_a_refused_recording_names_the_users_file_not_the_copy(study, tmp_path):
    text = (study / "recordings" / "anna.asc").read_text()
    lab_file = tmp_path / "lab export 07.asc"
    lab_file.write_text(text[: text.rfind("\n", 0, len(text) // 2) + 10])
    path = tmp_path / "broken.yaml"
    path.write_text(
        "name: broken\nseed: 3\npaths: {runs: runs}\nmodels: {folds: 2}\nexperiments:\n  screen:\n"
        "    schedule: {scenarios_by_people: {2: 2, 3: 2}}\n    stimuli: {render: false, voices: false}\n"
        f"    participants: {{source: recorded, files: [{{id: p1, path: '{lab_file}'}}]}}\n"
        "    window_sizes: [12]\n"
    )
    with pytest.raises(DataError) as error:
        run_protocol(load_protocol(path), until="participants")
    message = str(error.value)
    assert message.startswith(f"{lab_file}:") and "the file ends in the middle" in message
    assert "raw" not in message


def _gaze_csv(asc, target):
    """The ASC recording's samples as the plain gaze CSV (blink flags, VFRAME messages in a message column)."""
    recording = read_eyelink(asc)
    gaze = recording.gaze()
    table = pd.DataFrame(
        {
            "time_ms": gaze["time_ms"],
            "x_px": gaze["x_px"],
            "y_px": gaze["y_px"],
            "pupil": gaze["pupil"].fillna(0.0),
            "blink": gaze["blink"].astype(int),
            "message": "",
        }
    )
    sync = recording.frame_sync
    at = np.searchsorted(table["time_ms"].to_numpy(), sync["time_ms"].to_numpy())
    table.loc[at, "message"] = [f"!V VFRAME {f} 0 0 {v}" for f, v in zip(sync["frame"], sync["video"], strict=True)]
    table.to_csv(target, index=False)
    return target


def test_the_plain_gaze_csv_is_read_for_a_screen_recording(study, tmp_path):
    asc = study / "recordings" / "anna.asc"
    csv = _gaze_csv(asc, tmp_path / "anna.csv")
    renamed = tmp_path / "anna.txt"
    renamed.write_bytes(csv.read_bytes())
    assert [screen_reader(p) for p in (asc, csv, renamed)] == ["eyelink", "gaze_csv", "gaze_csv"]
    schedule = load_schedules(stage_dir(load_protocol(study / "simulated.yaml"), "schedule"))["screen"]
    tracks = target_tracks(schedule)
    from_asc = ingest_screen(asc, "anna", schedule, tracks, ScreenIngestConfig())
    from_csv = ingest_screen(renamed, "anna", schedule, tracks, ScreenIngestConfig())
    np.testing.assert_array_equal(from_csv.labels, from_asc.labels)
    assert from_csv.qc["device"] == "gaze_csv" and from_csv.qc["frames_kept"] == from_asc.qc["frames_kept"]
    assert "validation_left" not in from_csv.qc  # the CSV records no calibration


def _aoi_file(path, schedule, rows):
    pd.DataFrame(rows, columns=["frame", "target", "x_min_px", "y_min_px", "x_max_px", "y_max_px"]).to_csv(
        path, index=False
    )
    return path


def test_imported_aois_replace_the_schedules_boxes(study, tmp_path):
    protocol = load_protocol(study / "plain.yaml")
    run_protocol(protocol, until="participants")
    schedule = load_schedules(stage_dir(protocol, "schedule"))["screen"]
    n = schedule.n_frames
    # person_2 fills the screen on the first half of the frames; nobody is on it afterwards but on the
    # last frame, where the box covers only the top-left pixel.
    rows = [(f, "person_2", 0, 0, 1919, 1079) for f in range(n // 2)] + [(n - 1, "box", 0, 0, 1, 1)]
    aois = _aoi_file(tmp_path / "aois.csv", schedule, rows)
    _, folder, _ = _participants(study, "aois", experiments=("screen",), ingest={"screen": f"aois: '{aois}'"})
    labels, ids = load_labels(folder, "screen")
    before, _ = load_labels(stage_dir(protocol, "participants"), "screen")
    person_2 = schedule.target_names.index("person_2")
    # Every frame of the first half with gaze on the screen looks at person_2; no other frame looks at anyone.
    with_gaze = before[:, : n // 2] >= 0  # the schedule's boxes labelled these frames, so they had gaze
    assert (labels[:, : n // 2][with_gaze] == person_2).all()
    assert (labels[:, n // 2 : n - 1] == -1).all()
    assert set(np.unique(labels[:, : n // 2]).tolist()) <= {person_2, -1}
    assert (labels[:, : n // 2] == person_2).sum() >= with_gaze.sum()
    assert not np.array_equal(labels, before)


@pytest.mark.parametrize(
    ("rows", "match"),
    [
        ([(0, "person_9", 0, 0, 10, 10)], r"aois\.csv:2: target 'person_9' is not one of the stimulus's targets"),
        ([(0, "box", 0, 0, 10, 10), ("x", "box", 0, 0, 10, 10)], r"aois\.csv:3: frame is not a number"),
        ([(0, "box", 0, 0, 10, 10)], r"aois\.csv: the AOIs end at frame 0, the stimulus at frame 479"),
        ([(480, "box", 0, 0, 10, 10)], r"aois\.csv:2: frame 480 is not a frame of the stimulus \(0 to 479\)"),
        ([(479, "box", 0, 0, 10, 10), (479, "box", 0, 0, 9, 9)], r"aois\.csv:3: a second box for frame 479"),
        ([(479, "box", 10, 0, 0, 10)], r"aois\.csv:2: the box's maximum lies below its minimum"),
    ],
)
def test_an_aoi_file_that_does_not_match_the_stimulus_is_refused(screen_schedule, tmp_path, rows, match):
    path = _aoi_file(tmp_path / "aois.csv", screen_schedule, rows)
    with pytest.raises(DataError, match=match):
        imported_tracks(path, target_tracks(screen_schedule))


def test_an_aoi_file_without_a_box_column_names_it(screen_schedule, tmp_path):
    path = tmp_path / "aois.csv"
    path.write_text("frame,target,x_min_px\n0,box,1\n")
    with pytest.raises(DataError, match=r"aois\.csv:1: missing column y_min_px, x_max_px, y_max_px"):
        imported_tracks(path, target_tracks(screen_schedule))


def test_the_vr_precision_and_data_loss_rules_judge_an_eye_tracked_log_and_keep_a_head_only_one():
    rules = VRExcludeConfig(max_precision_rms_deg=0.5, max_data_loss_share=0.3, min_kept_share=0.6)
    eyes = {"precision_rms_deg": 0.8, "data_loss_share": 0.1, "kept_share": 0.9}
    assert exclusion(eyes, rules) == ("max_precision_rms_deg", "precision (RMS-S2S) 0.8 deg > 0.5")
    assert exclusion(eyes | {"precision_rms_deg": 0.2, "data_loss_share": 0.35}, rules) == (
        "max_data_loss_share",
        "data loss 35.0% of samples > 30.0%",
    )
    assert exclusion({"kept_share": 0.9}, rules) == ("", "")  # a head-only log: no precision, no loss
