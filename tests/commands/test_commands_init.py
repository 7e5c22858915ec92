"""``study init``: a study folder that validates, lives on its own, and never overwrites anything."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from study.cli import main
from study.commands.init import init_study, study_protocol_text
from study.errors import StudyError
from study.protocol import load_protocol
from study.resources import DEFAULT_QUESTIONNAIRE, PAPER_PLAN, bundled_protocols

FILES = ["README.md", "analysis.yaml", "protocol.yaml", "questionnaire.yaml"]


def _design(protocol) -> dict:
    """A protocol's study design: everything but its name and the files and folders it names."""
    data = protocol.model_dump(exclude={"name", "paths"})
    data["survey"].pop("questionnaire")
    data["analysis"].pop("plan")
    return data


@pytest.mark.parametrize("design", ["paper", "demo"])
def test_both_designs_write_a_folder_that_validates_and_points_into_itself(tmp_path, design):
    folder = init_study(tmp_path / "gaze-study", design=design)
    assert folder == (tmp_path / "gaze-study").absolute()
    assert sorted(p.name for p in folder.iterdir()) == FILES

    protocol = load_protocol(folder / "protocol.yaml")
    root = folder.resolve()
    assert protocol.name == "gaze-study"
    assert protocol.survey.questionnaire == root / "questionnaire.yaml"
    assert protocol.analysis.plan == root / "analysis.yaml"
    assert protocol.run_dir == root / "runs" / "gaze-study"
    assert protocol.report_dir == root / "reports" / "gaze-study"
    # the design itself is the bundled one, key for key
    assert _design(protocol) == _design(load_protocol(bundled_protocols()[design]))
    assert (folder / "questionnaire.yaml").read_bytes() == DEFAULT_QUESTIONNAIRE.read_bytes()
    assert (folder / "analysis.yaml").read_bytes() == PAPER_PLAN.read_bytes()
    # the protocol names its files by relative paths, so the folder works wherever it is moved
    raw = yaml.safe_load((folder / "protocol.yaml").read_text())
    assert raw["survey"]["questionnaire"] == "questionnaire.yaml" and raw["analysis"]["plan"] == "analysis.yaml"
    assert raw["paths"] == {"runs": "runs", "reports": "reports"}


def test_the_protocol_keeps_the_designs_comments(tmp_path):
    folder = init_study(tmp_path / "s")
    text = (folder / "protocol.yaml").read_text()
    # the paper protocol's explanations are what a researcher edits by
    assert "# 1920 x 1080 at 24 fps" in text and "early_stopping: validation" in text
    assert "protocols/paper.yaml" not in text and "../" not in text


def test_a_moved_study_folder_still_validates_against_its_own_files(tmp_path):
    init_study(tmp_path / "first", design="demo")
    moved = Path(shutil.move(tmp_path / "first", tmp_path / "elsewhere" / "second"))
    protocol = load_protocol(moved / "protocol.yaml")
    assert protocol.survey.questionnaire == moved.resolve() / "questionnaire.yaml"
    assert protocol.run_dir.parent == moved.resolve() / "runs"


def test_readme_says_what_each_file_is_and_which_commands_to_run(tmp_path):
    readme = (init_study(tmp_path / "my-study", design="demo") / "README.md").read_text()
    for name in ("protocol.yaml", "questionnaire.yaml", "analysis.yaml"):
        assert f"`{name}`" in readme
    for command in ("validate protocol.yaml", "run protocol.yaml --until dataset", "run protocol.yaml  "):
        assert f"study {command}" in readme
    assert "runs/my-study/" in readme and "reports/my-study/index.html" in readme
    assert "What to change first" in readme


def test_a_non_empty_folder_is_refused_and_left_untouched(tmp_path):
    folder = tmp_path / "taken"
    folder.mkdir()
    (folder / "notes.txt").write_text("my notes")
    with pytest.raises(StudyError) as error:
        init_study(folder)
    message = str(error.value)
    assert "\n" not in message and str(folder) in message and "not empty" in message
    assert [p.name for p in folder.iterdir()] == ["notes.txt"]
    assert (folder / "notes.txt").read_text() == "my notes"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"], "no temporary folder is left beside it"


def test_the_command_line_refuses_with_one_line_and_status_2(tmp_path, capsys):
    folder = tmp_path / "taken"
    folder.mkdir()
    (folder / "protocol.yaml").write_text("name: mine\n")
    assert main(["init", str(folder), "--design", "demo"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("study: error: ") and "not empty" in err and "\n" not in err
    assert (folder / "protocol.yaml").read_text() == "name: mine\n"


def test_the_command_line_writes_a_folder_and_says_how_to_validate_it(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "pilot", "--design", "demo"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "study validate pilot/protocol.yaml" in out
    assert main(["validate", "pilot/protocol.yaml"]) == 0


def test_an_existing_empty_folder_is_filled(tmp_path):
    (tmp_path / "empty").mkdir()
    folder = init_study(tmp_path / "empty", design="demo")
    assert sorted(p.name for p in folder.iterdir()) == FILES


def test_a_file_in_the_way_is_refused(tmp_path):
    (tmp_path / "study").write_text("x")
    with pytest.raises(StudyError, match="exists and is not a folder"):
        init_study(tmp_path / "study")
    assert (tmp_path / "study").read_text() == "x"


def test_an_unknown_design_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(StudyError, match=r"unknown design 'pilot'; choose one of demo, paper"):
        init_study(tmp_path / "s", design="pilot")
    assert not (tmp_path / "s").exists()


def test_a_folder_name_a_protocol_cannot_take_is_made_into_one(tmp_path):
    folder = init_study(tmp_path / "My gaze study (2025)", design="demo")
    assert load_protocol(folder / "protocol.yaml").name == "My-gaze-study-2025"


def test_rewriting_replaces_keys_in_place_adds_missing_ones_and_keeps_comments():
    text = (
        "name: old  # the study\n"
        "seed: 1\n"
        "survey:\n"
        "  respondents: {experts: 1, novices: 2}\n"
        "analysis:\n"
        "  plan: ../analysis/paper.yaml   # the plan\n"
        "  # trailing comment\n"
        "models:\n"
        "  folds: 3\n"
    )
    rewritten = study_protocol_text(text, "demo", "new")
    assert rewritten.startswith("name: new\n")
    assert "  plan: analysis.yaml   # the plan\n  # trailing comment\nmodels:" in rewritten
    assert "survey:\n  questionnaire: questionnaire.yaml\n  respondents:" in rewritten
    assert rewritten.endswith("paths:\n  runs: runs\n  reports: reports\n")
    assert yaml.safe_load(rewritten)["models"] == {"folds": 3}


def test_rewriting_refuses_a_section_it_cannot_edit_safely():
    with pytest.raises(RuntimeError, match="not in block style"):
        study_protocol_text("name: x\nsurvey: {respondents: {experts: 1}}\n", "demo", "x")
