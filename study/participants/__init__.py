"""Participants: simulated or recorded recordings, gaze labels and quality control (paper sections 3.1.4, 3.2).

The stage :func:`run` writes each experiment's raw device files (simulated in
the devices' own formats, or copies of recorded ones), reads them back through
:mod:`study.ingest` exactly as real recordings, labels every frame with the
target looked at and writes a quality-control table.

Notes
-----
The simulator's agreement level is its *oracle ceiling*: the share of kept
(participant, frame) samples whose label is the frame's majority label
(:func:`oracle_ceiling`), the best any stimulus-only predictor can score on
those samples. The defaults are calibrated on the paper's full schedules with
15 participants per experiment to lie near the paper's training accuracies:
screen 67.3% (mean of 4 simulation seeds, 66.4-67.8%; the paper about 67%),
VR 75.0% (mean of 4 seeds, 73.8-76.4%; the paper about 75%). Smaller groups
agree more with their own majority (4 participants: about 76% and 80%).
The stage prints the ceiling of every run in its summary line.
"""

from study.participants.asc import write_asc
from study.participants.attention import NOTHING, Looks, cue_channels, salience, simulate_looks
from study.participants.config import (
    ParticipantsConfig,
    ScreenParticipantsConfig,
    VRParticipantsConfig,
    for_experiment,
)
from study.participants.ingestion import ingest_screen, ingest_vr
from study.participants.labelling import (
    EXCLUDED,
    label_screen_frames,
    label_vr_steps,
    majority_labels,
    oracle_ceiling,
)
from study.participants.metadata import draw_ages, draw_group, participant_ids
from study.participants.qc import QC_COLUMNS, qc_row, qc_table
from study.participants.simulate_screen import EyeRecording, frame_onsets_ms, simulate_eye_recording
from study.participants.simulate_vr import simulate_head_recording, write_headset_csv
from study.participants.stage import PARTICIPANT_COLUMNS, run, simulate_participant
from study.participants.targets import TargetTracks, target_tracks

__all__ = [
    "EXCLUDED",
    "NOTHING",
    "PARTICIPANT_COLUMNS",
    "QC_COLUMNS",
    "EyeRecording",
    "Looks",
    "ParticipantsConfig",
    "ScreenParticipantsConfig",
    "TargetTracks",
    "VRParticipantsConfig",
    "cue_channels",
    "draw_ages",
    "draw_group",
    "for_experiment",
    "frame_onsets_ms",
    "ingest_screen",
    "ingest_vr",
    "label_screen_frames",
    "label_vr_steps",
    "majority_labels",
    "oracle_ceiling",
    "participant_ids",
    "qc_row",
    "qc_table",
    "run",
    "salience",
    "simulate_eye_recording",
    "simulate_head_recording",
    "simulate_looks",
    "simulate_participant",
    "target_tracks",
    "write_asc",
    "write_headset_csv",
]
