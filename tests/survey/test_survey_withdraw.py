"""Withdrawal: ``study responses withdraw PROTOCOL CODE`` deletes a respondent everywhere and reruns the stages."""

from __future__ import annotations

import json
import sqlite3
from contextlib import closing

import pandas as pd

from study.cli import main
from study.commands.survey import export_responses, open_web_store, web_database
from study.protocol import load_protocol
from study.runner import run_protocol

from _survey_data import fake_stage, small_plan, write_protocol


def small_protocol(tmp_path, videos_dir, survey=""):
    plan = small_plan(tmp_path)
    path = write_protocol(
        tmp_path, "source: web\n" + survey, robot_dir=videos_dir, extra=f"analysis:\n  plan: {plan}\n"
    )
    protocol = load_protocol(path)
    fake_stage(protocol.run_dir, "robot")  # write_protocol copied the videos in
    fake_stage(protocol.run_dir, "train")
    return path, protocol


def rows(database, query):
    with closing(sqlite3.connect(database)) as db:
        return db.execute(query).fetchall()


def test_a_withdrawn_respondent_is_deleted_everywhere_and_the_stages_rerun(tmp_path, videos_dir, capsys):
    path, protocol = small_protocol(tmp_path, videos_dir)
    codes = []
    with open_web_store(protocol) as store:
        for index in range(8):
            group = "expert" if index % 2 else "novice"
            panel = {"panel": "prolific", "participant": f"pid{index}", "study": "st", "session": None}
            token = store.start("web", panel=panel)
            r = store.submit_demographics(token, {"age": str(20 + index), "gender": "female", "familiarity": group})
            for position in (1, 2):
                r = store.submit_ratings(
                    token, position, {i: str(1 + (index + position) % 5) for i in r.permutations[position - 1]}
                )
            codes.append(r.code)
    export_responses(protocol)
    reports = run_protocol(protocol, only="survey") + run_protocol(protocol, only="analysis")
    assert [r.status for r in reports] == ["ran", "ran"]
    analysis = protocol.run_dir / "analysis" / "analysis.json"
    assert json.loads(analysis.read_text())["n_subjects"] == 8

    # By the panel's participant id (what a Prolific participant writes in a message).
    assert main(["responses", "withdraw", str(path), "pid3"]) == 0
    gone = codes[3]
    printed = capsys.readouterr().out
    assert "stage survey rerun" in printed and "stage analysis rerun" in printed

    database = web_database(protocol).removeprefix("sqlite:///")
    assert rows(database, "select count(*) from respondents") == [(7,)]
    assert rows(database, f"select count(*) from respondents where code = '{gone}'") == [(0,)]
    assert rows(database, "select count(*) from answers") == [(7 * 20,)]
    assert rows(database, "select participant from panel_links where participant = 'pid3'") == []
    assert len(rows(database, "select * from panel_links")) == 7
    for table in (
        protocol.run_dir / "web_responses.csv",
        protocol.run_dir / "survey" / "responses.csv",
        protocol.run_dir / "survey" / "quality.csv",
    ):
        frame = pd.read_csv(table, dtype=str)
        assert gone not in set(frame.respondent) and frame.respondent.nunique() == 7, table
    stage_db = protocol.run_dir / "survey" / "responses.sqlite"
    assert rows(stage_db, f"select count(*) from respondents where code = '{gone}'") == [(0,)]
    assert json.loads(analysis.read_text())["n_subjects"] == 7
    # Logged without the code, the panel id or anything else about the respondent.
    (line,) = (protocol.run_dir / "withdrawals.log").read_text().splitlines()
    assert "one respondent withdrawn" in line and gone not in line and "pid3" not in line
    assert "expert" not in line and "novice" not in line

    # Nobody by that code any more: one line, exit 2, nothing else changed.
    assert main(["responses", "withdraw", str(path), gone]) == 2
    assert f"no respondent with code or panel id {gone!r}" in capsys.readouterr().err
    assert len((protocol.run_dir / "withdrawals.log").read_text().splitlines()) == 1

    # When the study closes, the panel links go: the answers stay.
    assert main(["responses", "forget-panel", str(path)]) == 0
    assert "7 panel links deleted" in capsys.readouterr().out
    assert rows(database, "select count(*) from panel_links") == [(0,)]
    assert rows(database, "select count(*) from answers") == [(7 * 20,)]


def test_withdrawal_by_panel_id_deletes_everyone_who_started_with_it(tmp_path, videos_dir, capsys):
    # A participant who opened the panel's link twice is two respondents with one panel id: withdrawing
    # by that id deletes both (the first full, the second stopped after the demographics), nobody else.
    # (A second start is refused by default; a protocol that allows repeats, or a database from before, has both.)
    path, protocol = small_protocol(tmp_path, videos_dir, "web: {panel: {kind: prolific, allow_repeats: true}}\n")
    kept = []
    with open_web_store(protocol) as store:
        for index, pid in enumerate(["twice", "other", "twice"]):
            panel = {"panel": "prolific", "participant": pid, "study": "st", "session": None}
            token = store.start("web", panel=panel)
            r = store.submit_demographics(token, {"age": "30", "gender": "female", "familiarity": "expert"})
            if index < 2:
                for position in (1, 2):
                    r = store.submit_ratings(token, position, {i: "4" for i in r.permutations[position - 1]})
            if pid == "other":
                kept.append(r.code)
    assert main(["responses", "withdraw", str(path), "twice"]) == 0
    database = web_database(protocol).removeprefix("sqlite:///")
    assert rows(database, "select code from respondents") == [(kept[0],)]
    assert rows(database, "select count(*) from answers") == [(20,)]
    assert rows(database, "select participant from panel_links") == [("other",)]
    assert "withdrawn: 2 respondents deleted from the web database" in capsys.readouterr().out
    (line,) = (protocol.run_dir / "withdrawals.log").read_text().splitlines()
    assert "2 respondents withdrawn" in line and "twice" not in line
    assert main(["responses", "withdraw", str(path), "twice"]) == 2
