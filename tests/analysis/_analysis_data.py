"""Hand-made response tables for the analysis and report tests (import as ``_analysis_data``)."""

from __future__ import annotations

import numpy as np
import pandas as pd


def make_responses(
    n_by_group: dict[str, int],
    statements: int = 3,
    seed: int = 0,
    vr_shift: float = 0.4,
    expert_shift: float = 0.6,
    likert: bool = True,
) -> pd.DataFrame:
    """Long-format responses like the survey stage's, drawn with a subject random intercept."""
    rng = np.random.default_rng(seed)
    rows = []
    for group, count in n_by_group.items():
        for k in range(count):
            subject = f"{group[0].upper()}{k:02d}"
            level = rng.normal(0, 0.6)
            # Counterbalanced as the survey does it: every other subject sees the VR video first.
            sequence = "AB" if k % 2 == 0 else "BA"
            for s in range(1, statements + 1):
                for model in ("screen", "vr"):
                    position = 1 if (model == "screen") == (sequence == "AB") else 2
                    mean = 3 + level + (vr_shift if model == "vr" else 0) + (expert_shift if group == "expert" else 0)
                    score = mean + rng.normal(0, 0.8)
                    if likert:
                        score = float(np.clip(np.round(score), 1, 5))
                    rows.append(
                        {
                            "respondent": subject,
                            "knowledge": group,
                            "sequence": sequence,
                            "model": model,
                            "video_position": position,
                            "statement": f"s{s}",
                            "statement_position": s,
                            "score": score,
                            "started_at": "2024-06-01T10:00:00",
                            "submitted_at": "2024-06-01T10:10:00",
                        }
                    )
    return pd.DataFrame(rows)
