"""A recorded study with one participant from every tracker kind, run to the dataset.

The screen participants are one EyeLink recording written in each tracker's own format
(tests/_tracker_files.py): read back through its reader and aligned by its own way of marking
the clip's frames, each must label the clip's frames as the EyeLink file does.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from _bids_validator import VALIDATOR, validate
from _tracker_files import (
    write_begaze,
    write_eye_headset,
    write_iohub_file,
    write_neon,
    write_pupil_export,
    write_titta,
    write_tobii_pro_lab,
)

from study.commands.export import export_bids
from study.dataset.windows import load_datasets
from study.errors import DataError
from study.ingest import read_eyelink, read_headset
from study.participants import load_labels, load_qc
from study.protocol import load_protocol
from study.runner import run_protocol, stage_dir

from _participants_recorded import write_recorded_study

SCREEN = {
    "anna": "recordings/anna.asc",
    "tobii": "recordings/anna_prolab.tsv",
    "titta": "recordings/anna_titta.tsv",
    "iohub": "recordings/anna.hdf5",
    "pupil": "recordings/anna_pupil/000/gaze_positions.csv",
    "smi": "recordings/anna_begaze.txt",
    "neon": "recordings/anna_neon/info.json",
}


VR = {"carl": "recordings/carl.csv", "carleyes": "recordings/carl_eyes.csv"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("trackers")
    write_recorded_study(root, name="base")
    recordings = root / "recordings"
    anna = read_eyelink(recordings / "anna.asc")
    write_tobii_pro_lab(anna, recordings / "anna_prolab.tsv")
    write_titta(anna, recordings / "anna_titta.tsv")
    write_iohub_file(anna, recordings / "anna.hdf5")
    write_pupil_export(anna, recordings / "anna_pupil" / "000")
    write_begaze(anna, recordings / "anna_begaze.txt")
    write_neon(anna, recordings / "anna_neon")
    write_eye_headset(read_headset(recordings / "carl.csv"), recordings / "carl_eyes.csv")
    text = (root / "base.yaml").read_text()

    def files(people):
        return "".join(f"        - {{id: {who}, path: {path}}}\n" for who, path in people.items())

    text = re.sub(r"(  screen:\n(?:.*\n)*?      files:\n)(?:        - .*\n)+", lambda m: m[1] + files(SCREEN), text)
    text = re.sub(r"(  vr:\n(?:.*\n)*?      files:\n)(?:        - .*\n)+", lambda m: m[1] + files(VR), text)
    path = root / "trackers.yaml"
    path.write_text(text.replace("name: base", "name: trackers"))
    protocol = load_protocol(path)
    run_protocol(protocol, until="dataset")
    return protocol


def test_every_tracker_labels_the_frames_as_the_eyelink_file(run):
    folder = stage_dir(run, "participants")
    qc = load_qc(folder, "screen").set_index("participant")
    assert qc["device"].to_dict() == {
        "anna": "eyelink",
        "tobii": "tobii_pro_lab",
        "titta": "titta",
        "iohub": "iohub",
        "pupil": "pupil_core",
        "smi": "begaze",
        "neon": "neon",
    }
    labels, ids = load_labels(folder, "screen", analysed=False)
    assert ids == list(SCREEN)
    reference = labels[0]
    assert (reference >= 0).mean() > 0.5
    # The formats that carry the per-frame VFRAME messages frame every sample as the ASC does.
    for who in ("titta", "iohub", "pupil", "smi"):
        np.testing.assert_array_equal(labels[ids.index(who)], reference, err_msg=who)
    # Pro Lab's one VideoStimulusStart (Neon's CLIP_START event) places the frames at exactly 1000/24 ms: a
    # frame's first sample may move by one where the simulated VFRAME times were rounded to the millisecond.
    for who in ("tobii", "neon"):
        assert (labels[ids.index(who)] == reference).mean() > 0.98, who
    assert qc.loc["titta", "samples_valid"] == qc.loc["anna", "samples_valid"]


def test_eye_tracked_headset_labels_its_gaze_not_its_turned_head(run):
    folder = stage_dir(run, "participants")
    qc = load_qc(folder, "vr").set_index("participant")
    assert qc["device"].to_dict() == {"carl": "quest", "carleyes": "headset_eye"}
    # Precision and data loss of the eye-tracked log's gaze in the world (none for a head-only log).
    assert qc.loc["carleyes", "precision_rms_deg"] >= 0 and qc.loc["carleyes", "quality_fixations"] > 0
    assert 0 <= qc.loc["carleyes", "data_loss_share"] < 0.1 and np.isnan(qc.loc["carl", "precision_rms_deg"])
    labels, ids = load_labels(folder, "vr", analysed=False)
    # The eye log's head is turned 12 deg off the gaze; its gaze is the head log's direction, so its
    # labels are the head-yaw labels of carl's own log wherever the 2-D offset agrees with the yaw one.
    assert (labels[1] == labels[0]).mean() > 0.99 and (labels[1] >= 0).mean() > 0.9


@pytest.mark.skipif(not VALIDATOR.is_file(), reason="bids-validator-deno (the test extra) is not installed")
def test_the_bids_export_carries_every_tracker_and_validates(run, tmp_path):
    export = export_bids(run, tmp_path / "bids")
    report = validate(export.folder, tmp_path)
    assert [i for i in report["issues"]["issues"] if i["severity"] == "error"] == []
    assert sorted(report["summary"]["subjects"]) == sorted([*SCREEN, *VR])
    neon = json.loads(
        (export.folder / "sub-neon" / "beh" / "sub-neon_task-screen_recording-eye1_physio.json").read_text()
    )
    assert neon["Manufacturer"] == "Pupil Labs" and neon["DeviceSerialNumber"] == "123456"
    assert "1970" in neon["timestamp"]["Description"] and neon["RecordedEye"] == "cyclopean"
    # The eye-tracked headset's gaze: world and eye-in-head directions, the head turned 12 deg off the gaze.
    motion = export.folder / "sub-carleyes" / "motion"
    physio = json.loads((motion / "sub-carleyes_task-vr_recording-eye1_physio.json").read_text())
    assert physio["SampleCoordinateSystem"] == "gaze-in-world" and physio["eye_in_head_yaw"]["Units"] == "deg"
    gaze = pd.read_csv(motion / "sub-carleyes_task-vr_recording-eye1_physio.tsv.gz", sep="\t", header=None)
    gaze.columns = physio["Columns"]
    head = read_headset(stage_dir(run, "participants") / "vr" / "raw" / "carl.csv")
    assert len(gaze) == len(head)
    np.testing.assert_allclose(gaze["x_coordinate"], head["yaw_deg"], atol=1e-5)
    np.testing.assert_allclose(gaze["eye_in_head_yaw"], -12.0, atol=1e-5)
    beh = export.folder / "sub-tobii" / "beh"
    sidecar = json.loads((beh / "sub-tobii_task-screen_recording-eye1_physio.json").read_text())
    assert sidecar["Manufacturer"] == "Tobii" and sidecar["RecordedEye"] == "left"
    assert len(list(beh.glob("*_physio.tsv.gz"))) == 2  # Pro Lab's two eyes
    events = pd.read_csv(beh / "sub-tobii_task-screen_events.tsv", sep="\t")
    # Every screen subject's frames are placed (Titta's messages and Pupil's annotations were copied into raw/
    # beside their gaze files, and read there).
    frames = {
        who: len(pd.read_csv(export.folder / f"sub-{who}" / "beh" / f"sub-{who}_task-screen_events.tsv", sep="\t"))
        for who in SCREEN
    }
    assert len(set(frames.values())) == 1, frames
    assert (stage_dir(run, "participants") / "screen" / "raw" / "titta" / "anna_titta_msg.tsv").is_file()
    # The clip start placed every frame: onsets 1/24 s apart.
    assert np.diff(events["onset"].to_numpy()[:3]) == pytest.approx([1 / 24, 1 / 24], abs=1e-3)


def test_the_dataset_holds_every_tracker_participant(run):
    datasets = load_datasets(stage_dir(run, "dataset"))
    assert datasets[("screen", 12)].participant_ids == tuple(SCREEN)
    assert datasets[("vr", 12)].participant_ids == tuple(VR)


def test_a_folder_of_recordings_with_one_name_is_refused(tmp_path):
    from study.participants.config import ScreenParticipantsConfig
    from study.participants.recordings import recorded_files

    for who in ("p1", "p2"):
        (tmp_path / who / "000").mkdir(parents=True)
        (tmp_path / who / "000" / "gaze_positions.csv").write_text("gaze_timestamp,norm_pos_x\n")
    config = ScreenParticipantsConfig(source="recorded", folder=tmp_path, pattern="*/000/gaze_positions.csv")
    with pytest.raises(DataError, match=r"are named 'gaze_positions' and would share one participant id"):
        recorded_files(config, tmp_path / "raw", ".asc")
