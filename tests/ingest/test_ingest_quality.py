"""Data quality (study.ingest.quality): precision, data loss and valid samples per eye, by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from study.ingest.config import EventDetectionConfig, ScreenExcludeConfig
from study.ingest.events import ScreenGeometry
from study.ingest.quality import QUALITY_COLUMNS, data_quality
from study.ingest.recording import EyeLinkRecording
from study.participants.qc import exclusion

GEOMETRY = ScreenGeometry(1920, 1080, 0.531, 0.299, 0.6)
# One pixel right of the centre: atan(0.531 m / 1920 px / 0.6 m), in degrees.
ONE_PX_DEG = math.degrees(math.atan(0.531 / 1920 / 0.6))


def binocular(n: int = 1000) -> EyeLinkRecording:
    """1000 Hz, both eyes at the centre, x alternating 960/961 px; the left eye lost 100 samples, the right 200."""
    t = 50_000.0 + np.arange(n)
    x = np.where(np.arange(n) % 2 == 0, 960.0, 961.0)
    left_x, right_x = x.copy(), x.copy()
    left_x[100:200] = np.nan  # the left eye lost for 100 samples
    right_x[150:350] = np.nan  # the right for 200, overlapping 50 of the left's
    samples = pd.DataFrame(
        {
            "time_ms": t,
            "block": np.zeros(n, np.int32),
            "x_left_px": left_x,
            "y_left_px": 540.0,
            "pupil_left": 800.0,
            "x_right_px": right_x,
            "y_right_px": 540.0,
            "pupil_right": 800.0,
        }
    )
    blocks = pd.DataFrame({"block": [0], "eyes": ["LR"], "rate_hz": [1000.0], "n_samples": [n]})
    events = pd.DataFrame({"kind": [], "eye": [], "start_ms": [], "end_ms": []})
    return EyeLinkRecording(None, samples, pd.DataFrame(), events, blocks, pd.DataFrame())  # type: ignore[arg-type]


def test_data_loss_and_valid_share_per_eye_by_hand():
    quality = data_quality(binocular(), GEOMETRY, EventDetectionConfig())
    # 1000 expected samples; no eye valid in 150-199 (50); left valid 900, right 800.
    assert quality.data_loss_share == pytest.approx(50 / 1000)
    assert (quality.valid_share_left, quality.valid_share_right) == (0.9, 0.8)
    # A window of the clip: samples 100-299 (200 expected): none valid in 150-199, left valid in 200-299,
    # right only in 100-149.
    quality = data_quality(binocular(), GEOMETRY, EventDetectionConfig(), window_ms=(50_100.0, 50_300.0))
    assert quality.data_loss_share == pytest.approx(50 / 200)
    assert (quality.valid_share_left, quality.valid_share_right) == (0.5, 0.25)
    # 100 samples never written (600-699) are lost as well as the 50 without an eye.
    gappy = binocular()
    gappy = EyeLinkRecording(
        None, gappy.samples.drop(index=range(600, 700)), *(gappy.messages, gappy.events, gappy.blocks, gappy.frame_sync)
    )  # type: ignore[arg-type]
    assert data_quality(gappy, GEOMETRY, EventDetectionConfig()).data_loss_share == pytest.approx(150 / 1000)


def test_precision_by_hand():
    # Both eyes alternate 0 and ONE_PX_DEG: every sample-to-sample step is one pixel's angle, so RMS-S2S is
    # ONE_PX_DEG; the SD of two values half the time each is half of it. The mean of the two eyes where both
    # are valid keeps the alternation; I-VT (30 deg/s over 20 ms) finds the still stretches as fixations.
    quality = data_quality(binocular(), GEOMETRY, EventDetectionConfig())
    assert quality.fixations >= 2
    assert quality.precision_rms_deg == pytest.approx(ONE_PX_DEG, rel=1e-6)
    assert quality.precision_sd_deg == pytest.approx(ONE_PX_DEG / 2, rel=1e-3)
    row = quality.row()
    assert list(row) == list(QUALITY_COLUMNS)  # (both eyes recorded: every column, in qc.csv's order)


@pytest.mark.parametrize(
    ("row", "rules", "expected"),
    [
        (
            {"precision_rms_deg": 0.31, "data_loss_share": 0.1, "kept_share": 0.9},
            {"max_precision_rms_deg": 0.25},
            ("max_precision_rms_deg", "precision (RMS-S2S) 0.31 deg > 0.25"),
        ),
        (
            {"precision_rms_deg": 0.2, "data_loss_share": 0.35, "kept_share": 0.9},
            {"max_precision_rms_deg": 0.25, "max_data_loss_share": 0.3},
            ("max_data_loss_share", "data loss 35.0% of samples > 30.0%"),
        ),
        # No fixation to measure precision in: the rule keeps the participant.
        (
            {"precision_rms_deg": np.nan, "data_loss_share": 0.1, "kept_share": 0.9},
            {"max_precision_rms_deg": 0.25},
            ("", ""),
        ),
    ],
)
def test_data_quality_exclusion_rules(row, rules, expected):
    assert exclusion(row, ScreenExcludeConfig(**rules)) == expected
