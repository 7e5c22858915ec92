"""The questionnaire format and the paper's instrument."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from study.errors import ProtocolError
from study.survey import load_questionnaire

from _survey_data import QUESTIONNAIRE

# Paper, Table 1, typed from the paper.
TABLE_1 = [
    "I feel satisfied with the interaction of the robot in the video.",
    "I'm satisfied with the robot's coordination with people's movements in the video.",
    "I believe the robot in the video is a great social companion.",
    "The robot's interaction with the people in the video felt remarkably human-like to me.",
    "The robot in the video appears so lifelike that I can easily imagine it as a living being.",
    "The robot in the video pays good attention to the people around it.",
    "The robot behaved intelligently in the video.",
    "In my opinion, the robot demonstrates a good understanding of the people in the video.",
    "The robot in the video responded adeptly to the actions of the people.",
    "The robot in the video exhibited a solid understanding of the actions of the people.",
]


def test_paper_questionnaire_is_table_1(questionnaire):
    assert [item.text for item in questionnaire.items] == TABLE_1
    assert questionnaire.item_ids == [f"s{i}" for i in range(1, 11)]
    assert questionnaire.scale.points == [1, 2, 3, 4, 5]
    assert questionnaire.scale.anchors[1] == "totally disagree"
    assert questionnaire.scale.anchors[5] == "totally agree"
    assert questionnaire.subscales == {
        "satisfaction": ["s1", "s2"],
        "human_likeness": ["s3", "s4", "s5"],
        "attention_and_intelligence": ["s6", "s7"],
        "understanding": ["s8", "s9", "s10"],
    }
    assert [d.id for d in questionnaire.demographics] == ["age", "gender", "familiarity"]
    assert questionnaire.groups == ["expert", "novice"]
    assert questionnaire.anonymous


def test_reverse_coding_and_subscale_lookup(tmp_path):
    path = tmp_path / "q.yaml"
    path.write_text(GOOD.replace("- {id: b, text: B}", "- {id: b, text: B, reverse: true}"))
    q = load_questionnaire(path)
    assert q.coded("a", 2) == 2
    assert [q.coded("b", s) for s in (1, 2, 5)] == [5, 4, 1]  # min + max - score on 1..5
    assert q.subscale_of("b") == "both" and q.subscale_of("c") == ""


GOOD = textwrap.dedent(
    """\
    id: q
    title: T
    consent: C
    scale:
      anchors: {1: low, 5: high}
    items:
      - {id: a, text: A}
      - {id: b, text: B}
      - {id: c, text: C}
    subscales:
      both: [a, b]
    demographics:
      - {id: group, label: G, type: choice, options: [expert, novice]}
    group_by: group
    """
)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("- {id: b, text: B}", "- {id: a, text: B}", r"q\.yaml:6: items: .*item id 'a' appears twice"),
        ("both: [a, b]", "both: [a, z]", r"q\.yaml:10: subscales: both: unknown item 'z'"),
        (
            "anchors: {1: low, 5: high}",
            "anchors: {1: low}",
            r"q\.yaml:5: scale.anchors: the end point 5 needs a verbal anchor",
        ),
        (
            "anchors: {1: low, 5: high}",
            "anchors: {1: low, 5: high, 7: x}",
            r"q\.yaml:5: scale.anchors: score 7 is outside",
        ),
        ("group_by: group", "group_by: age", r"q\.yaml:14: group_by: must name a choice demographic .*got 'age'"),
        ("scale:\n  anchors", "scale:\n  max: 1\n  anchors", r"q\.yaml:5: scale\.max: must be > min \(1\), got 1"),
        ("title: T", "title: T\ncolour: red", r"q\.yaml:3: colour: unknown key"),
        ("- {id: a, text: A}", "- {id: a, txt: A}", r"q\.yaml:7: items\[0\]\.text: required key is missing"),
        ("- {id: a, text: A}", "- {id: 1a, text: A}", r"q\.yaml:7: items\[0\]\.id: must match the pattern"),
        ("options: [expert, novice]", "options: []", r"q\.yaml:13: demographics\[0\]: .*needs options"),
        (
            "- {id: group,",
            "- {id: email, label: E, type: text}\n  - {id: group,",
            r"q\.yaml:12: demographics: .email' identifies a respondent",
        ),
        ("items:", "items: [", r"q\.yaml:\d+: malformed YAML"),
    ],
)
def test_malformed_questionnaire_is_refused_with_file_line_and_key(tmp_path, old, new, match):
    assert old in GOOD
    path = tmp_path / "q.yaml"
    path.write_text(GOOD.replace(old, new))
    with pytest.raises(ProtocolError, match=match):
        load_questionnaire(path)


def test_missing_questionnaire_file(tmp_path):
    with pytest.raises(ProtocolError, match=r"nope\.yaml: file not found"):
        load_questionnaire(tmp_path / "nope.yaml")


def test_good_example_loads(tmp_path):
    path = tmp_path / "q.yaml"
    path.write_text(GOOD)
    assert load_questionnaire(path).item_ids == ["a", "b", "c"]
    assert Path(QUESTIONNAIRE).is_file()


# Translations (<questionnaire>.<language>.yaml) are checked in test_survey_i18n.py.
SHIPPED = sorted(p for p in Path(QUESTIONNAIRE).parent.glob("*.yaml") if p.name.count(".") == 1)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_questionnaire_loads(path):
    questionnaire = load_questionnaire(path)
    assert questionnaire.items and questionnaire.groups
