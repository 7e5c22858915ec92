"""Calibration quality per eye (qc.csv's calibration columns) and the declared exclusion rules, unit by unit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from study.ingest import read_eyelink
from study.ingest.config import ScreenExcludeConfig, VRExcludeConfig
from study.participants.qc import (
    CALIBRATION_COLUMNS,
    QC_COLUMNS,
    TRACKER_COLUMNS,
    calibration_quality,
    exclusion,
    qc_table,
)

BINOCULAR = Path(__file__).parents[1] / "ingest" / "fixtures" / "eyelink" / "eyelink_binocular_example.asc"


def test_a_binocular_file_gives_each_eye_its_own_columns():
    # The file's lines (hand-read): "!CAL VALIDATION HV9 LR LEFT GOOD ERROR 0.41 avg. 0.64 max OFFSET 0.35 deg.
    # 12.5,9.6 pix.", the RIGHT one "0.31 avg. 0.84 max OFFSET 0.27 deg. 9.2,8.4 pix.", and one DRIFTCORRECT
    # per eye, 0.06 deg (left) and 0.39 deg (right).
    row = calibration_quality(read_eyelink(BINOCULAR), "LR")
    assert row == {
        "tracker": "EYELINK II CL v6.14 Mar  6 2020 (EyeLink Portable Duo)",
        "tracking_mode": "head-stabilised",
        "calibration_type": "HV9 P-CR",
        **{
            f"{name}_{eye}{unit}": value
            for eye, values in {
                "left": (1, 1, "GOOD", 0.41, 0.64, 0.35, 12.5, 9.6, 1, 0.06, 0.06),
                "right": (1, 1, "GOOD", 0.31, 0.84, 0.27, 9.2, 8.4, 1, 0.39, 0.39),
            }.items()
            for (name, unit), value in zip(
                [
                    ("calibrations", ""),
                    ("validations", ""),
                    ("validation", ""),
                    ("error_avg", "_deg"),
                    ("error_max", "_deg"),
                    ("offset", "_deg"),
                    ("offset_x", "_px"),
                    ("offset_y", "_px"),
                    ("drift_corrections", ""),
                    ("drift_mean", "_deg"),
                    ("drift_max", "_deg"),
                ],
                values,
                strict=True,
            )
        },
    }
    assert set(row) == set(TRACKER_COLUMNS) | {c.format(eye=e) for e in ("left", "right") for c in CALIBRATION_COLUMNS}


def test_a_file_without_calibration_lines_has_counts_of_zero_and_empty_results():
    class Bare:
        calibrations = pd.DataFrame(columns=["kind", "eye", "result", "error_avg_deg", "error_max_deg"])

    row = calibration_quality(Bare(), "R")
    assert (row["calibrations_right"], row["validations_right"], row["validation_right"]) == (0, 0, "")
    assert np.isnan(row["error_avg_right_deg"]) and "validation_left" not in row


def test_the_table_keeps_only_the_eyes_someone_recorded():
    counts = dict.fromkeys(c for c in QC_COLUMNS if c not in ("excluded", "exclusion_reason"))
    table = qc_table([counts | calibration_quality(read_eyelink(BINOCULAR), "L")])
    assert "validation_left" in table and not [c for c in table.columns if "right" in c]
    assert table["excluded"].tolist() == [""]


GOOD = {"validation_left": "GOOD", "error_avg_left_deg": 0.4, "error_max_left_deg": 0.8, "kept_share": 0.9}


@pytest.mark.parametrize(
    ("rules", "row", "expected"),
    [
        ({}, {**GOOD, "validation_left": "POOR"}, ("", "")),  # no rule declared: nobody excluded
        ({"validation": "POOR"}, {**GOOD, "validation_left": "FAIR"}, ("", "")),
        (
            {"validation": "FAIR"},
            {**GOOD, "validation_left": "FAIR"},
            ("validation", "left eye's last validation FAIR"),
        ),
        # a binocular participant fails when either eye does
        (
            {"validation": "POOR"},
            {**GOOD, "validation_right": "POOR", "error_max_right_deg": 3.0},
            ("validation", "right eye's last validation POOR"),
        ),
        (
            {"max_avg_error_deg": 0.3},
            GOOD,
            ("max_avg_error_deg", "left eye's last validation: average error 0.4 deg > 0.3"),
        ),
        ({"max_error_deg": 0.8}, GOOD, ("", "")),  # the limit itself passes
        (
            {"require_validation": True},
            {**GOOD, "validation_left": ""},
            ("require_validation", "no validation of the left eye"),
        ),
        ({"min_kept_share": 0.9}, GOOD, ("", "")),
        ({"min_kept_share": 0.95}, GOOD, ("min_kept_share", "kept 90.0% of frames < 95.0%")),
        # the rules are tried in their documented order: validation before min_kept_share
        (
            {"validation": "POOR", "min_kept_share": 0.95},
            {**GOOD, "validation_left": "POOR"},
            ("validation", "left eye's last validation POOR"),
        ),
    ],
)
def test_the_first_rule_that_applies_names_the_exclusion(rules, row, expected):
    assert exclusion(row, ScreenExcludeConfig(**rules)) == expected


def test_the_headset_is_judged_on_data_loss_alone():
    assert exclusion({"kept_share": 0.5}, VRExcludeConfig(min_kept_share=0.6))[0] == "min_kept_share"
    with pytest.raises(ValueError, match="validation"):
        VRExcludeConfig.model_validate({"validation": "POOR"})
