"""Printable forms and their manifest (`study forms`), and reading the robot stage's blinding."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from study.commands.survey import write_forms
from study.errors import DataError
from study.protocol import load_protocol
from study.robot.files import read_blinding

from _survey_data import write_protocol


def statement_order(html: str, position: int) -> list[str]:
    section = html.split(f'id="video-{position}"')[1].split("</section>")[0]
    return list(dict.fromkeys(re.findall(rf'name="v{position}_(s\d+)"', section)))


def test_forms_and_manifest(protocol, questionnaire):
    folder = write_forms(protocol)
    assert folder == protocol.run_dir / "forms"
    manifest = pd.read_csv(folder / "manifest.csv")
    assert manifest.code.tolist() == ["E01", "E02", "N01", "N02", "N03", "N04"]
    assert manifest.sequence.tolist() == ["AB", "BA", "AB", "BA", "AB", "BA"]
    assert sorted(p.name for p in folder.glob("*.html")) == [f"{c}.html" for c in sorted(manifest.code)]
    for record in manifest.itertuples():
        html = (folder / record.form).read_text()
        assert re.findall(r"<h2>(Video \d)</h2>", html) == ["Video 1", "Video 2"]
        # Respondents cannot tell the models apart from the form.
        for word in ("screen", "vr", "lstm", "transformer"):
            assert not re.search(rf"\b{word}\b", html, re.IGNORECASE)
        # The statement orders on the form are the manifest's.
        for position in (1, 2):
            assert statement_order(html, position) == getattr(record, f"video_{position}_statements").split()
        # Self-contained and printable: no remote resources, print CSS inline, one page per video.
        assert not re.search(r'(src|href)="(https?:)?//', html)
        assert "@media print" in html and "break-before: page" in html
        # The video links to the robot stage's file of the right condition.
        sources = re.findall(r'<video controls preload="metadata" src="([^"]+)"', html)
        model = record.video_1_model
        linked = protocol.run_dir / "robot" / "videos" / record.video_1_file
        assert (folder / sources[0]).resolve() == linked.resolve()
        assert json.loads((protocol.run_dir / "robot" / "blinding.json").read_text())[record.video_1_file] == model
    first = (folder / "E01.html").read_text()
    assert first.count('type="radio"') == 2 * 10 * 5 + 2 + 4  # ratings, familiarity, gender
    assert questionnaire.items[0].text in first and "totally disagree" in first


def test_forms_without_videos_and_with_embedded_videos(tmp_path, videos_dir):
    bare = load_protocol(write_protocol(tmp_path / "a"))
    folder = write_forms(bare, tmp_path / "out")
    html = (folder / "N04.html").read_text()
    assert "<video" not in html and "The researcher shows you Video 2." in html
    assert pd.read_csv(folder / "manifest.csv").video_1_file.isna().all()
    embedded = load_protocol(write_protocol(tmp_path / "b", "forms: {embed_videos: true}\n", robot_dir=videos_dir))
    html = (write_forms(embedded) / "E01.html").read_text()
    assert html.count('src="data:video/mp4;base64,') == 2


def test_forms_are_replaced_as_a_whole(protocol):
    folder = write_forms(protocol)
    (folder / "stale.html").write_text("old")
    write_forms(protocol)
    assert not (folder / "stale.html").exists()
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".forms")]


@pytest.mark.parametrize(
    ("blinding", "match"),
    [
        ("{not json", r"blinding\.json: not valid JSON"),
        ('["a.mp4"]', r"blinding\.json: expected a mapping of blinded video file name -> condition"),
        ('{"k3f9.mp4": "vr"}', r"blinding\.json: no video for condition 'screen' \(has: vr\)"),
        ('{"k3f9.mp4": "vr", "q7b2.mp4": "vr"}', r"two videos for condition 'vr'"),
        ('{"k3f9.mp4": "vr", "gone.mp4": "screen"}', r"video 'gone\.mp4' \(screen\) not found under .*videos"),
        ('{"k3f9.mp4": "vr", "../../etc/passwd": "screen"}', r"not found"),
    ],
)
def test_malformed_blinding_is_refused(tmp_path, videos_dir, blinding, match):
    robot = tmp_path / "robot"
    shutil.copytree(videos_dir, robot)
    (robot / "blinding.json").write_text(blinding)
    with pytest.raises(DataError, match=match):
        read_blinding(robot, ["screen", "vr"])


def test_blinding_accepts_names_with_folder_or_without_suffix(tmp_path, videos_dir):
    robot = tmp_path / "robot"
    shutil.copytree(videos_dir, robot)
    (robot / "blinding.json").write_text('{"videos/k3f9.mp4": "vr", "q7b2": "screen", "x.mp4": "third"}')
    videos = read_blinding(robot, ["screen", "vr"])
    assert {c: v.name for c, v in videos.items()} == {"vr": "k3f9.mp4", "screen": "q7b2.mp4"}
    assert read_blinding(tmp_path / "nowhere", ["screen", "vr"]) is None
    assert isinstance(videos["vr"].path, Path)
