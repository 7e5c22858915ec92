"""read_eyelink on every form of ASC file that real labs produce (issue 12), each on a small fixture.

The fixtures in tests/ingest/fixtures/eyelink/forms/ are written from the EyeLink 1000 Plus User Manual
(section 4, "Data files"; the EDF2ASC options) and the line shapes that users report; the real files
beside them are pymovements' (MIT).
"""

from __future__ import annotations

import math

import numpy as np

from study.ingest import read_eyelink
from study.ingest.recording import DRIFT_CORRECTION_COLUMNS, VALIDATION_POINT_COLUMNS

from _ingest_asc import FIXTURES


def test_validation_offsets_points_and_drift_corrections_of_a_real_file():
    rec = read_eyelink(FIXTURES / "eyelink_binocular_example.asc")
    validation = rec.calibrations[rec.calibrations["kind"] == "validation"]
    # "!CAL VALIDATION HV9 LR LEFT  GOOD ERROR 0.41 avg. 0.64 max  OFFSET 0.35 deg. 12.5,9.6 pix."
    assert validation.iloc[0][["eye", "offset_deg", "offset_x_px", "offset_y_px"]].tolist() == ["LEFT", 0.35, 12.5, 9.6]
    assert validation.iloc[1][["eye", "offset_deg", "offset_x_px", "offset_y_px"]].tolist() == ["RIGHT", 0.27, 9.2, 8.4]
    calibration = rec.calibrations[rec.calibrations["kind"] == "calibration"]
    assert calibration["offset_deg"].isna().all() and len(calibration) == 2

    points = rec.validation_points
    assert list(points.columns) == list(VALIDATION_POINT_COLUMNS)
    assert len(points) == 18 and (points["eye"] == "LEFT").sum() == 9
    # "VALIDATE LR 4POINT 4 RIGHT  at 1805,540  OFFSET 0.84 deg.  18.9,33.2 pix." (line 107)
    row = points[points["line"] == 107].iloc[0]
    assert row[["eye", "point", "target_x_px", "target_y_px", "error_deg", "offset_x_px", "offset_y_px"]].tolist() == [
        "RIGHT",
        4,
        1805.0,
        540.0,
        0.84,
        18.9,
        33.2,
    ]
    assert row["time_ms"] == 1395411.0

    drift = rec.drift_corrections
    assert list(drift.columns) == list(DRIFT_CORRECTION_COLUMNS)
    # "DRIFTCORRECT LR RIGHT at 960,540  OFFSET 0.39 deg.  0.7,-17.2 pix."
    assert drift.iloc[1][
        ["eye", "target_x_px", "target_y_px", "offset_deg", "offset_x_px", "offset_y_px", "line"]
    ].tolist() == ["RIGHT", 960.0, 540.0, 0.39, 0.7, -17.2, 126]


def test_blocks_say_mode_mount_and_recording_config_and_the_header_names_the_tracker():
    rec = read_eyelink(FIXTURES / "eyelink_binocular_example.asc")
    block = rec.blocks.iloc[0]
    assert block[["mode", "mount", "recording_config", "rate_hz", "eyes", "sample_type"]].tolist() == [
        "head-stabilised",
        "BTABLER",
        "CR 1000 2 1 LR",
        1000.0,
        "LR",
        "GAZE",
    ]
    assert rec.header["TRACKER"] == "EYELINK II CL v6.14 Mar  6 2020 (EyeLink Portable Duo)"
    assert rec.header["VERSION"] == "EYELINK II 1"
    assert rec.header["PREAMBLE"].splitlines()[3] == "VERSION: EYELINK II 1"


def test_no_validation_points_or_drift_corrections_give_empty_tables(write_asc):
    from _ingest_asc import HEADER, MONO_START, sample

    rec = read_eyelink(write_asc([*HEADER, *MONO_START, sample(1000, 1.0, 2.0, 3.0), "END\t1001 \tSAMPLES\tEVENTS"]))
    assert list(rec.validation_points.columns) == list(VALIDATION_POINT_COLUMNS) and len(rec.validation_points) == 0
    assert list(rec.drift_corrections.columns) == list(DRIFT_CORRECTION_COLUMNS) and len(rec.drift_corrections) == 0
    assert rec.header["TRACKER"] == "" and rec.blocks["mode"].tolist() == ["head-stabilised"]
    assert not math.isnan(rec.blocks["rate_hz"].iloc[0]) and np.isnan(rec.calibrations["offset_deg"].to_numpy()).all()
