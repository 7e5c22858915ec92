"""Helpers of the survey tests: the paper's questionnaire, tiny videos, a small protocol (import as ``_survey_data``).

They live here, not in conftest.py: tests/ has no packages, so a module named
``conftest`` is whichever folder's conftest Python imported first.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
QUESTIONNAIRE = ROOT / "questionnaires" / "nao_gaze_evaluation.yaml"


def make_mp4(path: Path, colour: tuple[int, int, int], frames: int = 8) -> Path:
    """A tiny H.264 video of one colour (64 x 48 px, 8 fps), through imageio-ffmpeg's ffmpeg."""
    import imageio_ffmpeg

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(
        str(path), (64, 48), fps=8, codec="libx264", pix_fmt_out="yuv420p", output_params=["-loglevel", "error"]
    )
    writer.send(None)
    frame = np.zeros((48, 64, 3), np.uint8)
    frame[:] = colour
    for _ in range(frames):
        writer.send(frame.tobytes())
    writer.close()
    return path


def make_film(path: Path, *codecs: str, seconds: float = 2.0, sound: bool | str = True) -> Path:
    """A filmed session's stand-in: ffmpeg's test pattern (320 x 240, 25 fps), with a 440 Hz tone as its sound.

    ``codecs`` are ffmpeg's output options (default: its choice for the file's extension); ``sound``
    may be another lavfi audio source.
    """
    import subprocess

    import imageio_ffmpeg

    inputs = ["-f", "lavfi", "-i", f"testsrc=size=320x240:rate=25:duration={seconds}"]
    if sound:
        source = sound if isinstance(sound, str) else f"sine=frequency=440:duration={seconds}"
        inputs += ["-f", "lavfi", "-i", source]
    path.parent.mkdir(parents=True, exist_ok=True)
    ffmpeg = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y"]
    subprocess.run([*ffmpeg, *inputs, *codecs, str(path)], check=True)
    return path


def fake_stage(folder: Path, name: str) -> Path:
    """Stage ``name``'s folder under the run folder ``folder`` as completed: a manifest the runner accepts."""
    import json

    stage = folder / name
    stage.mkdir(parents=True, exist_ok=True)
    (stage / "manifest.json").write_text(json.dumps({"output_hash": f"{name}-test", "outputs": {}}))
    return stage


def small_plan(folder: Path) -> str:
    """The paper's analysis plan up to its extras, uncorrected, as ``folder/small.yaml``; returns its name."""
    from study.analysis import PAPER_PLAN

    plan = PAPER_PLAN.read_text()
    (folder / "small.yaml").write_text(plan[: plan.index("  # Beyond the paper: rank-based")] + "corrections: []\n")
    return "small.yaml"


def write_protocol(
    folder: Path,
    survey: str = "",
    robot_dir: Path | None = None,
    name: str = "t",
    questionnaire: Path | None = None,
    extra: str = "",
) -> Path:
    """A small protocol in ``folder`` whose runs go to ``folder/runs``; copies the robot folder in.

    ``survey`` is YAML added to the survey section; ``questionnaire`` replaces the paper's; ``extra``
    is YAML of other sections, added at the end.
    """
    import shutil

    text = textwrap.dedent(
        f"""\
        name: {name}
        seed: 11
        paths: {{runs: runs, reports: reports}}
        experiments:
          screen: {{}}
        survey:
          questionnaire: {questionnaire or QUESTIONNAIRE}
          respondents: {{experts: 2, novices: 4}}
        """
    ) + textwrap.indent(textwrap.dedent(survey), "  ")
    text += textwrap.dedent(extra)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "protocol.yaml"
    path.write_text(text)
    if robot_dir is not None:
        shutil.copytree(robot_dir, folder / "runs" / name / "robot", dirs_exist_ok=True)
    return path


def played(client: Any, token: str, position: int, end_s: float = 1.5) -> None:
    """Post the playback events of a video played to its end (``end_s``) at once.

    The tiny test videos (1 s and 1.5 s) last less than ``survey.web.watch_tolerance_s`` (2 s): an end
    reported at once is within it, so the server's watch-to-the-end check passes without waiting.
    """
    for kind, at in (("play", 0.0), ("ended", end_s)):
        answer = client.post(f"/s/{token}/video/{position}/playback", data={"kind": kind, "t": f"{at:.3f}"})
        assert answer.status_code == 204, answer.text
