"""What the study power tests share (import as ``_power_inputs``): a pilot run's responses, a tiny protocol
whose analysis plan adds to the paper plan's ``apriori`` section.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from _tiny_protocol import write_tiny

# The pilot: 2 novices and 2 experts, each rating every statement once per video. Cell means:
# screen 3 (novice) and 4 (expert), vr 3.5 and 5; residuals from the cell means (-1, -0.5), (1, 0.5),
# (-1, -1), (1, 1), so the pooled SD is sqrt(6.5 / (2 levels x (4 - 2))) and the pooled correlation
# 3 / sqrt(4 x 2.5).
PILOT = [("p1", "novice", 2, 3), ("p2", "novice", 4, 4), ("p3", "expert", 3, 4), ("p4", "expert", 5, 6)]


def pilot_run(root: Path, people: list[tuple[str, str, int, int]] = PILOT) -> Path:
    """A finished pilot's run folder ``root/pilot`` holding only a survey stage with ``people``'s responses."""
    survey = root / "pilot" / "survey"
    survey.mkdir(parents=True)
    rows = [
        {"respondent": who, "knowledge": group, "model": model, "statement": f"s{i}", "score": score}
        for i in range(1, 11)
        for who, group, screen, vr in people
        for model, score in (("screen", screen), ("vr", vr))
    ]
    pd.DataFrame(rows).to_csv(survey / "responses.csv", index=False)
    (survey / "manifest.json").write_text(json.dumps({"stage": "survey", "outputs": {}}), encoding="utf-8")
    return root / "pilot"


def tiny_with_apriori(folder: Path, extra: str) -> Path:
    """The tiny protocol in ``folder`` with the paper plan whose ``apriori`` section gets ``extra`` (indented YAML)."""
    from study.resources import PAPER_PLAN

    default = "    default: {f: 0.25, correlation: 0.5}\n"
    plan = PAPER_PLAN.read_text(encoding="utf-8").replace(default, default + extra)
    assert extra in plan
    (folder / "plan.yaml").write_text(plan, encoding="utf-8")
    protocol = write_tiny(folder)
    protocol.write_text(protocol.read_text() + "analysis: {plan: plan.yaml}\n", encoding="utf-8")
    return protocol
