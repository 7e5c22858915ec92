"""Filmed sessions as the survey's conditions (``robot.films``): imported, blinded, served, rated and analysed."""

from __future__ import annotations

import json
import os
import re
import signal

import httpx
import numpy as np
import pandas as pd
import pytest
from _survey_servers import complete_over_http, free_port, start_serve, wait_until_healthy

from study._manifest import hash_file
from study._video import read_frame, read_video_info, top_level_boxes
from study.cli import main
from study.context import missing_files, undeclared_files
from study.protocol import load_protocol
from study.report.sections import add_films, robot_section, survey_section
from study.report.tables import TableWriter
from study.robot.config import FilmsConfig
from study.robot.files import PUBLISHES, blinded_names, read_blinding, read_films
from study.robot.films import import_film
from study.robot.session import MARKER_S, TONE_HZ
from study.runner import run_protocol, stage_config, stage_dir, stage_seed

from _survey_data import fake_stage, make_film, small_plan, write_protocol

MPEG4_AVI = ("-c:v", "mpeg4", "-c:a", "pcm_s16le")
"""A camera's AVI: MPEG-4 part 2 video and PCM sound, which no browser plays."""
H264_MOOV_LAST = ("-c:v", "libx264", "-pix_fmt", "yuv420p")
"""An H.264 MP4 as ffmpeg writes it by default: its index (moov) after the samples."""


def films_protocol(tmp_path, screen: str = "takes/screen_take.avi", vr: str = "takes/vr_take.mp4", **checks):
    """A protocol whose survey shows two films of 2 s (robot.duration_s) and whose answers come from the web app."""
    films = "".join(f"\n    {key}: {value}" for key, value in checks.items())
    plan = small_plan(tmp_path)
    robot = f"robot:\n  duration_s: 2\n  films:\n    videos: {{screen: {screen}, vr: {vr}}}{films}\n"
    extra = f"{robot}analysis:\n  plan: {plan}\n"
    # A watch tolerance above the films' 2 s: the test's respondents post a film's end as soon as it starts.
    return write_protocol(tmp_path, "source: web\nweb: {watch_tolerance_s: 5}\n", extra=extra)


def import_films(path):
    """The robot stage through the runner, with the train stage as completed (the films need no predictor)."""
    protocol = load_protocol(path)
    fake_stage(protocol.run_dir, "train")
    (report,) = run_protocol(protocol, only="robot")
    return protocol, report


def test_two_films_are_imported_blinded_served_rated_and_analysed(tmp_path):
    make_film(tmp_path / "takes" / "screen_take.avi", *MPEG4_AVI)
    make_film(tmp_path / "takes" / "vr_take.mp4", *H264_MOOV_LAST, sound=False)
    path = films_protocol(tmp_path)
    protocol, report = import_films(path)
    robot = stage_dir(protocol, "robot")

    # Blinded as the renders are: the same names from the stage seed, the same key file.
    names = blinded_names(stage_seed(protocol, "robot"), ["screen", "vr"])
    videos = read_blinding(robot, ["screen", "vr"])
    assert {c: v.name for c, v in videos.items()} == names
    assert sorted(p.name for p in (robot / "videos").iterdir()) == sorted(names.values())
    assert sorted(p.name for p in robot.iterdir()) == ["blinding.json", "films.json", "manifest.json", "videos"]
    assert missing_files(robot, PUBLISHES) == [] and undeclared_files(robot, PUBLISHES) == []
    for video in videos.values():
        info = read_video_info(video.path)
        assert (info.video_codec, info.pix_fmt, info.container[:3]) == ("h264", "yuv420p", "mov")
        assert info.faststart and [b.kind for b in top_level_boxes(video.path)][:2] == ["ftyp", "moov"]
        assert info.duration_s == pytest.approx(2.0, abs=0.1) and info.frames == 50
    assert read_video_info(videos["screen"].path).audio_codec == "aac"
    assert read_video_info(videos["vr"].path).audio_codec is None
    films = {f.condition: f for f in read_films(robot)}
    assert films["screen"].action == "re-encoded" and films["screen"].source == "screen_take.avi"
    assert films["screen"].reasons == (
        "video mpeg4 yuv420p 320x240, not H.264 yuv420p",
        "sound pcm_s16le, not AAC",
        "container avi, not MP4",
    )
    # An H.264 film with its index at the end is remuxed, its frames copied, not re-encoded.
    assert films["vr"].action == "remuxed" and films["vr"].reasons == ("index (moov) after the samples (mdat)",)
    assert films["vr"].source_sha256 == hash_file(tmp_path / "takes" / "vr_take.mp4")
    assert "2 filmed videos imported: screen re-encoded (2 s, sound), vr remuxed (2 s, silent)" == report.summary

    # The real survey server serves them by position, as the blinded files, and nothing names a condition.
    port = free_port()
    server = start_serve(path, port)
    blinded = {video.path.read_bytes(): video.name for video in videos.values()}
    try:
        base = f"http://127.0.0.1:{port}"
        wait_until_healthy(base, server, timeout_s=30)
        with httpx.Client(base_url=base, timeout=10) as client:
            start = client.post("/start", data={"consent": "yes"})
            token = start.headers["location"].split("/")[2]
            about = {"age": "30", "gender": "female", "familiarity": "expert"}
            assert client.post(f"/s/{token}/demographics", data=about).status_code == 303
            served = set()
            for position in (1, 2):
                page = client.get(f"/s/{token}/video/{position}").text
                media = client.get(f"/s/{token}/video/{position}/media")
                assert media.status_code == 200 and media.headers["content-type"] == "video/mp4"
                served.add(blinded[media.content])
                words = page + " ".join(f"{k}: {v}" for k, v in media.headers.items())
                for secret in ("screen_take", "vr_take", *names.values()):
                    assert secret not in words
            assert served == set(names.values())
            for index in range(6):  # 2 experts and 4 novices, as the protocol plans
                group = "expert" if index < 2 else "novice"
                who = {"age": str(20 + index), "gender": "male", "familiarity": group}
                complete_over_http(client, who, str(1 + index % 5), str(1 + (2 * index + 1) % 5), end_s=2.0)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(10)

    reports = run_protocol(protocol, only="survey") + run_protocol(protocol, only="analysis")

    assert [r.status for r in reports] == ["ran", "ran"]
    responses = pd.read_csv(stage_dir(protocol, "survey") / "responses.csv")
    assert responses.respondent.nunique() == 6 and set(responses.video) == set(names.values())
    assert set(responses.model) == {"screen", "vr"}
    analysis = json.loads((stage_dir(protocol, "analysis") / "analysis.json").read_text())
    assert analysis["n_subjects"] == 6
    anova = pd.read_csv(stage_dir(protocol, "analysis") / "anova.csv")
    assert len(anova) and anova["p_unc"].notna().all()

    # The report says which videos the respondents saw, and where each film came from.
    config = stage_config(protocol, "report")
    tables = TableWriter(tmp_path / "report")
    section = robot_section(robot, config, tmp_path / "report" / "assets", report.summary)
    add_films(section, robot, tables)
    assert section.origin == "recorded" and section.origin_note.startswith("Filmed sessions of the robot")
    assert [v["name"] for v in section.videos] == [names["screen"], names["vr"]]
    table = pd.read_csv(tmp_path / "report" / "tables" / "robot_films.csv")
    assert list(table.source) == ["screen_take.avi", "vr_take.mp4"]
    assert list(table.source_codec) == ["mpeg4", "h264"] and list(table.audio_codec) == ["aac", "none"]
    assert table.source_sha256[1] == hash_file(tmp_path / "takes" / "vr_take.mp4")
    survey = survey_section(stage_dir(protocol, "survey"), config, tables)
    assert "They rated filmed sessions of the robot (robot.films)" in " ".join(survey.paragraphs)


def corrupt_film(path):
    """An H.264 film whose samples are overwritten in the middle: its header reads, its frames do not decode."""
    make_film(path, *H264_MOOV_LAST)
    data = bytearray(path.read_bytes())
    data[2000:40000] = b"\xab" * 38000
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("make", "checks", "message"),
    [
        (lambda p: p.write_bytes(b"RIFF\x00\x00\x00\x00AVI junk" * 50), {}, r"screen_take\.avi: no video stream"),
        (corrupt_film, {}, r"screen_take\.avi: does not decode as a video \(h264\): "),
        (lambda p: make_film(p, *MPEG4_AVI, seconds=4.0), {}, r"screen_take\.avi: lasts 4\.00 s, expected "
         r"robot\.duration_s 2 s within robot\.films\.duration_tolerance_s 0\.5 s"),
        (lambda p: make_film(p, *MPEG4_AVI, sound=False), {"audio": "required"}, r"has no sound, expected an audio"),
        (lambda p: p.write_bytes((p.parent / "vr_take.mp4").read_bytes()), {}, r"vr_take\.mp4: the same bytes as "
         r"screen_take\.avi \(condition 'screen'\); each condition needs a film of its own"),
    ],
)  # fmt: skip
def test_a_film_that_fails_a_check_is_refused_in_one_line_and_nothing_is_written(
    tmp_path, capsys, make, checks, message
):
    make_film(tmp_path / "takes" / "vr_take.mp4", *H264_MOOV_LAST)
    make(tmp_path / "takes" / "screen_take.avi")
    path = films_protocol(tmp_path, **{"duration_tolerance_s": 0.5, **checks})
    fake_stage(tmp_path / "runs" / "t", "train")
    assert main(["run", str(path), "--only", "robot", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"study: error: {tmp_path / 'takes'}") and re.search(message, err), err
    assert sorted(p.name for p in (tmp_path / "runs" / "t").iterdir()) == [".lock", "run.json", "train"]


def test_the_films_are_checked_when_the_protocol_loads(tmp_path, capsys):
    make_film(tmp_path / "takes" / "screen_take.avi", *MPEG4_AVI, seconds=0.2)
    cases = [
        ("takes/missing.mp4", r"protocol\.yaml:\d+: robot\.films\.videos\.vr: file not found"),
        ("takes/screen_take.avi", r"protocol\.yaml:\d+: robot\.films\.videos\.(vr|screen): the same file as "
         r"condition '(screen|vr)' \(screen_take\.avi\); each condition needs a film of its own"),
    ]  # fmt: skip
    for vr, message in cases:
        assert main(["validate", str(films_protocol(tmp_path, vr=vr))]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and re.search(message, err), err
    text = films_protocol(tmp_path).read_text().replace("{screen: takes/screen_take.avi, vr: takes/vr_take.mp4}",
                                                        "{screen: takes/screen_take.avi}")  # fmt: skip
    (tmp_path / "protocol.yaml").write_text(text)
    assert main(["validate", str(tmp_path / "protocol.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    missing = "robot.films.videos: no film for condition 'vr'; name every condition of survey.conditions (screen, vr)"
    assert "\n" not in err and missing in err
    text = (
        films_protocol(tmp_path)
        .read_text()
        .replace("  duration_s: 2\n", "  duration_s: 2\n  conditions: [awareness]\n")
    )
    (tmp_path / "protocol.yaml").write_text(text)
    make_film(tmp_path / "takes" / "vr_take.mp4", *H264_MOOV_LAST, seconds=0.2)
    assert main(["validate", str(tmp_path / "protocol.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert re.search(
        r"protocol\.yaml:\d+: robot\.conditions: awareness, but robot\.films films screen, vr; with", err
    ), err


def marked(tmp_path, name: str, tone_at_s: float, seconds: float, codecs: tuple[str, ...] = H264_MOOV_LAST) -> None:
    """A film of ``seconds`` whose sound is silent but for the session recorder's start tone at ``tone_at_s``."""
    end = tone_at_s + MARKER_S
    tone = f"aevalsrc=0.4*sin(2*PI*{TONE_HZ:g}*t)*between(t\\,{tone_at_s}\\,{end}):s=48000:d={seconds}"
    make_film(tmp_path / "takes" / name, *codecs, seconds=seconds, sound=tone)


def test_trim_to_marker_cuts_each_film_where_its_session_starts(tmp_path, capsys):
    marked(tmp_path, "screen_take.avi", 0.52, 3.0, MPEG4_AVI)
    marked(tmp_path, "vr_take.mp4", 0.8, 2.6)
    path = films_protocol(tmp_path, trim_to_marker="true", duration_tolerance_s=0.5)
    import_films(path)
    films = {f.condition: f for f in read_films(tmp_path / "runs" / "t" / "robot")}
    # Cut as the marker ends; robot.duration_s kept where the camera ran on, the rest where within the tolerance.
    cuts = {c: (f.trimmed_from_s, f.duration_s) for c, f in films.items()}
    assert cuts == {"screen": pytest.approx((0.72, 2.0), abs=0.02), "vr": pytest.approx((1.0, 1.6), abs=0.02)}
    assert {f.action for f in films.values()} == {"cut at the start marker and re-encoded"}
    # Too little left after the marker: refused as a film too short.
    marked(tmp_path, "vr_take.mp4", 0.8, 2.0)
    assert main(["run", str(path), "--only", "robot"]) == 2
    err = capsys.readouterr().err.strip()
    assert "vr_take.mp4: lasts 1.00 s after its start marker (of 2.00 s), expected robot.duration_s 2 s" in err


def test_a_browser_safe_film_is_copied_stream_by_stream_without_its_metadata(tmp_path):
    safe = ("-c:v", "libx264", "-pix_fmt", "yuv420p", "-c:a", "aac", "-movflags", "+faststart")
    source = make_film(tmp_path / "take.mp4", *safe, "-metadata", "title=screen condition, take 2")
    served = tmp_path / "video_0000.mp4"
    film = import_film("screen", source, served, FilmsConfig(videos={"screen": source}), 2.0)
    assert (film.action, film.reasons, film.audio_codec) == ("copied", (), "aac")
    assert np.array_equal(read_frame(source, 30), read_frame(served, 30))  # the same frames, not re-encoded
    assert b"screen condition" in source.read_bytes() and b"screen condition" not in served.read_bytes()
