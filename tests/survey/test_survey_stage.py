"""The survey stage through the runner, its protocol keys, and the researcher commands."""

from __future__ import annotations

import csv
import json
import shutil
import sqlite3
from contextlib import closing

import pandas as pd
import pytest
import yaml

from study.commands.survey import export_responses, import_responses, open_web_store, write_forms
from study.context import StageContext, missing_files, undeclared_files
from study.errors import DataError, ProtocolError
from study.progress import Progress
from study.protocol import load_protocol
from study.runner import run_protocol, stage_dir, stage_seed
from study.survey.files import PUBLISHES, RESPONSES_DB, load_responses, responses_file
from study.survey.stage import run

from _survey_data import QUESTIONNAIRE, ROOT, write_protocol


def fake_robot_stage(protocol, videos_dir):
    """The robot stage as completed: its videos, blinding.json and a manifest the runner accepts."""
    robot = protocol.run_dir / "robot"
    shutil.copytree(videos_dir, robot, dirs_exist_ok=True)
    (robot / "manifest.json").write_text(json.dumps({"output_hash": "robot-test", "outputs": {}}))


def test_demo_protocol_writes_forms_stores_simulated_responses_and_exports_them(tmp_path, videos_dir):
    demo = yaml.safe_load((ROOT / "protocols" / "demo.yaml").read_text())
    demo["paths"] = {"runs": str(tmp_path / "runs"), "reports": str(tmp_path / "reports")}
    demo["survey"]["questionnaire"] = str(QUESTIONNAIRE)
    (tmp_path / "demo.yaml").write_text(yaml.safe_dump(demo))
    protocol = load_protocol(tmp_path / "demo.yaml")
    fake_robot_stage(protocol, videos_dir)

    (report,) = run_protocol(protocol, only="survey")
    assert report.status == "ran"
    stage = protocol.run_dir / "survey"
    experts, novices = demo["survey"]["respondents"]["experts"], demo["survey"]["respondents"]["novices"]
    n = experts + novices
    assert len(list((stage / "forms").glob("*.html"))) == n
    assert len(pd.read_csv(stage / "manifest.csv")) == n
    with closing(sqlite3.connect(stage / "responses.sqlite")) as db:
        complete = "select count(*) from respondents where source = 'simulate' and submitted_at is not null"
        assert db.execute(complete).fetchone() == (n,)
        assert db.execute("select count(*) from answers").fetchone() == (n * 20,)
    table = pd.read_csv(stage / "responses.csv")
    assert len(table) == n * 20
    for column in (
        "respondent",
        "knowledge",
        "sequence",
        "model",
        "video_position",
        "statement",
        "statement_position",
        "score",
        "started_at",
        "submitted_at",
    ):
        assert column in table.columns
    people = table.drop_duplicates("respondent")
    assert people.knowledge.value_counts().to_dict() == {"novice": novices, "expert": experts}
    assert set(table.video) == {"k3f9.mp4", "q7b2.mp4"}
    assert f"{n} respondents ({experts} experts, {novices} novices; {n // 2} AB / {n // 2} BA)" in report.summary
    # Nothing but the declared outputs (no SQLite journal left behind), so a rerun is skipped.
    assert sorted(p.name for p in stage.iterdir()) == [
        "forms",
        "manifest.csv",
        "manifest.json",
        "quality.csv",
        "responses.csv",
        "responses.sqlite",
    ]
    # Careful simulated respondents (survey.simulate.careless_share is 0): 3 minutes per video page,
    # the whole video watched, no flag raised.
    quality = pd.read_csv(stage / "quality.csv")
    assert len(quality) == n and set(quality.seconds_video1) == {180.0} and set(quality.watched_video2) == {120.0}
    assert not quality[["attention_failed", "too_fast"]].any().any()
    assert undeclared_files(stage, PUBLISHES) == [] and missing_files(stage, PUBLISHES) == []
    # `study forms` plans with the runner's survey seed and robot folder, so its forms are the stage's.
    forms = write_forms(protocol, tmp_path / "printed")
    assert (forms / "manifest.csv").read_bytes() == (stage / "manifest.csv").read_bytes()
    (again,) = run_protocol(protocol, only="survey")
    assert again.status == "skipped"
    # The stage is reproducible: a forced rerun exports the same bytes.
    before = (stage / "responses.csv").read_bytes()
    run_protocol(protocol, only="survey", force=["survey"])
    assert (stage / "responses.csv").read_bytes() == before


def test_web_source_snapshots_the_web_database(tmp_path, videos_dir):
    protocol = load_protocol(write_protocol(tmp_path, "source: web\n", robot_dir=videos_dir))
    fake_robot_stage(protocol, videos_dir)
    with pytest.raises(DataError, match=r"survey\.sqlite: no web survey database"):
        run_protocol(protocol, only="survey")
    with open_web_store(protocol) as store:
        token = store.start("web")
        r = store.submit_demographics(token, {"age": "40", "gender": "undisclosed", "familiarity": "novice"})
        for position in (1, 2):
            for kind, media_s in (("play", 0.0), ("ended", 9.5)):
                store.playback(token, position, kind, media_s)
            store.submit_ratings(token, position, {i: "3" for i in r.permutations[position - 1]})
        store.start("web")  # consented, then left
    (report,) = run_protocol(protocol, only="survey")
    assert report.summary.endswith("20 answers, source web, 1 unfinished (kept, not exported)")
    # The snapshot holds both respondents and the four playback events, the pages' watch times' evidence.
    with closing(sqlite3.connect(protocol.run_dir / "survey" / RESPONSES_DB)) as db:
        assert db.execute("select count(*) from respondents").fetchone() == (2,)
        events = db.execute("select video_position, kind, media_s from playback_events order by id").fetchall()
    assert events == [(1, "play", 0.0), (1, "ended", 9.5), (2, "play", 0.0), (2, "ended", 9.5)]
    table = pd.read_csv(protocol.run_dir / "survey" / "responses.csv")
    assert table.respondent.unique().tolist() == [r.code] and len(table) == 20
    assert (protocol.run_dir / "survey.sqlite").is_file()  # the web database stays outside the stage folder
    # The loader the report uses: every column as text, an empty cell (no video recorded) as "".
    loaded = load_responses(protocol.run_dir / "survey")
    assert set(loaded.video) == {""} and set(loaded.score) == {"3"} and loaded.video_position.tolist()[:2] == ["1", "1"]
    assert responses_file(protocol.run_dir / "survey") == protocol.run_dir / "survey" / "responses.csv"
    with pytest.raises(DataError, match=r"nowhere/responses\.csv: not found; rerun the survey stage"):
        load_responses(tmp_path / "nowhere")


def test_the_stage_finds_the_web_database_in_the_run_folder_it_is_given(tmp_path, videos_dir):
    protocol = load_protocol(write_protocol(tmp_path, "source: web\n", robot_dir=videos_dir))
    with open_web_store(protocol) as store:
        token = store.start("web")
        r = store.submit_demographics(token, {"age": "31", "gender": "female", "familiarity": "expert"})
        for position in (1, 2):
            store.submit_ratings(token, position, {i: "4" for i in r.permutations[position - 1]})

    robot = tmp_path / "copied" / "robot"
    shutil.copytree(stage_dir(protocol, "robot"), robot)

    def context(output, run_dir):
        output.mkdir(parents=True)
        return StageContext(
            "survey",
            stage_seed(protocol, "survey"),
            {"robot": robot},
            output,
            Progress(quiet=True),
            protocol.name,
            run_dir,
        )

    # Neither the output nor the robot folder is in the run folder: the database is found through ctx.run_dir.
    summary = run(protocol.survey, context(tmp_path / "elsewhere" / "survey", protocol.run_dir))
    assert summary.startswith("1 respondents (1 experts, 0 novices;")
    assert set(load_responses(tmp_path / "elsewhere" / "survey").score) == {"4"}
    # Called on its own, without a run folder, the stage looks beside its output folder.
    with pytest.raises(DataError, match=r"elsewhere/survey\.sqlite: no web survey database"):
        run(protocol.survey, context(tmp_path / "elsewhere" / "again", None))


def test_import_source_and_the_researcher_commands(tmp_path, videos_dir, questionnaire):
    rows = []
    for code, knowledge in (("E01", "expert"), ("N02", "novice")):
        record = {"code": code, "age": "30", "gender": "female", "familiarity": knowledge}
        record |= {f"v{v}s{n}": str((n + v) % 5 + 1) for v in (1, 2) for n in range(1, 11)}
        rows.append(record)
    data = tmp_path / "answers.csv"
    with open(data, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    survey = "source: import\nimport:\n  file: answers.csv\n  respondent: code\n  answers: 'v{video}s{number}'\n"
    protocol = load_protocol(write_protocol(tmp_path, survey, robot_dir=videos_dir))
    fake_robot_stage(protocol, videos_dir)
    run_protocol(protocol, only="survey")
    staged = pd.read_csv(protocol.run_dir / "survey" / "responses.csv")
    assert sorted(staged.respondent.unique()) == ["E01", "N02"] and set(staged.source) == {"import"}

    with pytest.raises(DataError, match=r"survey\.sqlite: no survey database yet"):
        export_responses(protocol)
    assert import_responses(protocol, data) == 2
    out = export_responses(protocol, tmp_path / "out" / "export.csv")
    exported = pd.read_csv(out)
    assert len(exported) == 40
    key = ["respondent", "video_position", "statement"]
    merged = exported.merge(staged, on=key, suffixes=("_web", "_stage"))
    assert len(merged) == 40 and (merged.score_web == merged.score_stage).all()
    assert (merged.model_web == merged.model_stage).all()
    with pytest.raises(DataError, match=r"answers\.csv:2: respondent 'E01' is already in the database"):
        import_responses(protocol, data)
    assert len(pd.read_csv(export_responses(protocol))) == 40  # the failed import added nothing


@pytest.mark.parametrize(
    ("survey", "match"),
    [
        ("source: import\n", r"protocol\.yaml:\d+: survey: source import needs import\.file"),
        ("source: paper\n", r"survey\.source: must be one of 'simulate', 'web' or 'import'"),
        ("conditions: [screen]\n", r"survey\.conditions: list should have at least 2 items"),
        ("conditions: [screen, screen]\n", r"survey\.conditions: condition 'screen' appears twice"),
        ("import: {answers: 'q{number}'}\n", r"survey\.import\.answers: must contain \{video\}"),
        ("import: {file: missing.csv}\n", r"survey\.import\.file: file not found"),
        ("simulate: {respondent_share: 1.5}\n", r"survey\.simulate\.respondent_share: must be < 1"),
        (
            "simulate: {cells: {s1: {screen: {novice: {mean: 6, sd: 1}}}}}\n",
            r"survey\.simulate\.cells\.s1\.screen\.novice\.mean: must be <= 5",
        ),
        ("web: {admin_token: short}\n", r"survey\.web\.admin_token: string should have at least 20 characters"),
        ("colour: blue\n", r"survey\.colour: unknown key"),
    ],
)
def test_bad_survey_keys_are_refused_when_the_protocol_loads(tmp_path, survey, match):
    with pytest.raises(ProtocolError, match=match):
        load_protocol(write_protocol(tmp_path, survey))


def test_web_database_key_accepts_a_path_or_a_url(tmp_path):
    protocol = load_protocol(write_protocol(tmp_path, "web: {database: data/answers.db}\n"))
    assert protocol.survey.web.database == f"sqlite:///{tmp_path / 'data' / 'answers.db'}"
    protocol = load_protocol(write_protocol(tmp_path, "web: {database: 'postgresql://u:p@db/survey'}\n"))
    assert protocol.survey.web.database == "postgresql://u:p@db/survey"


def test_questionnaire_that_lacks_a_group_is_refused(tmp_path):
    q = QUESTIONNAIRE.read_text().replace("      - {value: novice", "      - {value: beginner")
    (tmp_path / "q.yaml").write_text(q)
    # Refused when the protocol loads (the questionnaire is checked with it), before anything runs.
    with pytest.raises(ProtocolError, match=r"q\.yaml: group_by: question 'familiarity' needs an option 'novice'"):
        run_protocol(load_protocol(write_protocol(tmp_path, questionnaire=tmp_path / "q.yaml")), stages=_survey_only())
    assert not (tmp_path / "runs").exists()


def _survey_only():
    from study.runner import Stage

    return (Stage("survey", "study.survey:run", lambda p: p.survey),)
