"""Importing an online form tool's CSV: mapped columns, validated like web submissions, all or nothing."""

from __future__ import annotations

import csv

import pytest

from study.errors import DataError
from study.survey import SurveyStore, import_csv, plan_assignments
from study.survey.config import ImportConfig

MAPPING = ImportConfig(
    respondent="Respondent code",
    demographics={"age": "How old are you?", "gender": "Gender", "familiarity": "Robotics"},
    answers="Video {video} - Statement {number}",
    submitted_at="Timestamp",
    scores={"strongly agree": 5},
)
ANCHORS = {1: "totally disagree", 2: "disagree", 3: "neutral", 4: "agree", 5: "Strongly agree"}


@pytest.fixture
def plan(questionnaire):
    assignments = plan_assignments({"expert": 2, "novice": 2}, ["screen", "vr"], questionnaire.item_ids, 8)
    return {a.code: a for a in assignments}


def header():
    answers = [f"Video {v} - Statement {n}" for v in (1, 2) for n in range(1, 11)]
    return ["Timestamp", "Respondent code", "How old are you?", "Gender", "Robotics", *answers]


def score_of(code, video, number):
    return (len(code) + 3 * video + number) % 5 + 1


def row(code, knowledge="novice", words=False):
    values = {
        "Timestamp": "2024-03-05 14:30:00",
        "Respondent code": code,
        "How old are you?": "23",
        "Gender": "male",
        "Robotics": knowledge,
    }
    for v in (1, 2):
        for n in range(1, 11):
            score = score_of(code + "x" * (v == 2), v, n)
            values[f"Video {v} - Statement {n}"] = ANCHORS[score] if words and n % 2 else str(score)
    return values


def write(path, rows, fields=None):
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields or header())
        writer.writeheader()
        writer.writerows(rows)
    return path


@pytest.fixture
def store(tmp_path, questionnaire):
    with SurveyStore(f"sqlite:///{tmp_path / 'i.sqlite'}", questionnaire, ["screen", "vr"], seed=8) as s:
        yield s


def test_import_round_trip(tmp_path, store, plan):
    path = write(tmp_path / "export.csv", [row("E01", "expert", words=True), row("N02"), row("E02", "novice")])
    assert import_csv(store, path, MAPPING, plan) == 3
    table = store.long_table()
    assert len(table) == 60 and set(table.source) == {"import"}
    assert table.drop_duplicates("respondent").set_index("respondent").knowledge.to_dict() == {
        "E01": "expert",
        "E02": "novice",
        "N02": "novice",
    }  # knowledge is what they answered
    assert set(table.submitted_at) == {"2024-03-05T14:30:00+00:00"}
    for record in table.itertuples():
        number = int(record.statement[1:])
        code = record.respondent + "x" * (record.video_position == 2)
        assert record.score == score_of(code, record.video_position, number)
        # The manifest's orders decide which model each video position showed.
        assert record.model == plan[record.respondent].conditions[record.video_position - 1]


BAD = [
    # (change to row 2 of the file, expected message)
    ({"Respondent code": "X99"}, r"export\.csv:3: column 'Respondent code': respondent 'X99' is not in manifest\.csv"),
    ({"Respondent code": ""}, r"export\.csv:3: column 'Respondent code': respondent code is empty"),
    ({"Respondent code": "E01"}, r"export\.csv:3: respondent 'E01' appears twice \(first on line 2\)"),
    (
        {"How old are you?": "twenty"},
        r"export\.csv:3: column 'How old are you\?': must be a whole number, got 'twenty'",
    ),
    ({"Robotics": "guru"}, r"export\.csv:3: column 'Robotics': must be one of expert, novice, got 'guru'"),
    ({"Video 2 - Statement 7": ""}, r"export\.csv:3: column 'Video 2 - Statement 7': please choose an answer"),
    (
        {"Video 1 - Statement 10": "7"},
        r"export\.csv:3: column 'Video 1 - Statement 10': must be a score from 1 to 5, got '7'",
    ),
    (
        {"Video 1 - Statement 2": "maybe"},
        r"export\.csv:3: column 'Video 1 - Statement 2': must be a score from 1 to 5, got 'maybe'",
    ),
    ({"Timestamp": "yesterday-ish"}, r"export\.csv:3: column 'Timestamp': not a date and time: 'yesterday-ish'"),
]


@pytest.mark.parametrize(("change", "match"), BAD)
def test_bad_rows_are_refused_with_file_and_line_and_store_nothing(tmp_path, store, plan, change, match):
    path = write(tmp_path / "export.csv", [row("E01"), row("N01") | change, row("N02")])
    with pytest.raises(DataError, match=match):
        import_csv(store, path, MAPPING, plan)
    assert store.respondents() == []


def test_structural_problems(tmp_path, store, plan):
    missing = [f for f in header() if f != "Video 2 - Statement 4"]
    with pytest.raises(DataError, match=r"x\.csv:1: missing column 'Video 2 - Statement 4'$"):
        import_csv(store, write(tmp_path / "x.csv", [], missing), MAPPING, plan)
    with pytest.raises(DataError, match=r"y\.csv: no responses after the header row"):
        import_csv(store, write(tmp_path / "y.csv", []), MAPPING, plan)
    (tmp_path / "z.csv").write_text("")
    with pytest.raises(DataError, match=r"z\.csv: empty file"):
        import_csv(store, tmp_path / "z.csv", MAPPING, plan)
    short = tmp_path / "s.csv"
    write(short, [row("E01")])
    short.write_text(short.read_text() + "E02,1,2\n")
    with pytest.raises(DataError, match=r"s\.csv:3: expected 25 columns"):
        import_csv(store, short, MAPPING, plan)
    with pytest.raises(DataError, match=r"survey\.import\.demographics\.height: not a demographic"):
        import_csv(store, short, MAPPING.model_copy(update={"demographics": {"height": "H"}}), plan)
    # Importing a respondent twice, in two files, is refused too.
    import_csv(store, write(tmp_path / "ok.csv", [row("E01")]), MAPPING, plan)
    with pytest.raises(DataError, match=r"again\.csv:2: respondent 'E01' is already in the database"):
        import_csv(store, write(tmp_path / "again.csv", [row("E01")]), MAPPING, plan)


def test_answer_template_is_checked():
    with pytest.raises(ValueError, match=r"must contain \{video\} and \{statement\} or \{number\}"):
        ImportConfig(answers="Q{number}")
    with pytest.raises(ValueError, match=r"unknown placeholder \{item\}"):
        ImportConfig(answers="V{video}{statement}{item}")
