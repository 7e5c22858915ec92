"""A hand-made completed run: every stage folder the report reads, small enough for tests.

Import as ``_report_data``. The analysis folder comes from the real analysis stage
run through the runner on the hand-made responses. Files are named as the
stages' ``files.py`` name them, and folders as the runner places them.
"""

from __future__ import annotations

import json
from pathlib import Path

import imageio_ffmpeg
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from study._manifest import MANIFEST
from study.analysis import PAPER_PLAN
from study.participants.files import PARTICIPANTS, QC
from study.progress import Progress
from study.protocol import load_protocol
from study.robot.files import BLINDING, video_file
from study.runner import run_protocol, stage_dir
from study.survey.files import responses_file
from study.train.files import FIGURES, METRICS_JSON, SUMMARY_CSV

TARGETS = {
    "screen": ["person_1", "person_2", "person_3", "person_4", "box"],
    "vr": ["person_1", "person_2", "person_3"],
}


def write_mp4(path: Path, frames: int = 48, width: int = 64, height: int = 48, fps: int = 24) -> Path:
    """A tiny real H.264 MP4: a bright square moving across a changing background."""
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (width, height),
        fps=fps,
        codec="libx264",
        pix_fmt_in="rgb24",
        pix_fmt_out="yuv420p",
        macro_block_size=2,
    )
    writer.send(None)
    for i in range(frames):
        frame = np.zeros((height, width, 3), np.uint8)
        frame[:, :, 2] = (40 + 4 * i) % 256
        frame[10:26, i % (width - 16) : i % (width - 16) + 16, 1] = 255
        writer.send(frame.tobytes())
    writer.close()
    return path


def _manifest(folder: Path, stage: str, summary: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / MANIFEST).write_text(
        json.dumps(
            {
                "stage": stage,
                "summary": summary,
                "ended": "2024-06-01T10:00:00+00:00",
                "seconds": 1.5,
                "config_hash": "c" * 64,
                "output_hash": f"{stage:0<64}"[:64],
                "outputs": {},
            }
        )
    )


RATE_HZ = {"screen": 24.0, "vr": 25.0}
"""The hand-made clips' frame rates (the schedule's and the stimuli's)."""

FRAMES = {experiment: int(30 * rate) for experiment, rate in RATE_HZ.items()}
"""The hand-made clips' frames: 30 seconds each."""


def _experiment_dir(folder: Path, experiment: str) -> Path:
    """A stage folder's new sub-folder for one experiment."""
    sub = folder / experiment
    sub.mkdir(parents=True)
    return sub


def _schedule(folder: Path, experiments: list[str]) -> None:
    for experiment in experiments:
        sub = _experiment_dir(folder, experiment)
        persons = 4 if experiment == "screen" else 3
        rows = []
        for situation in range(6):
            row = {"situation_id": situation, "start_s": 5.0 * situation, "end_s": 5.0 * situation + 5}
            for k in range(1, persons + 1):
                activity = ["standing", "waving", "talking", "absent"][(situation + k) % 4]
                row[f"person_{k}_activity"] = activity
                row[f"person_{k}_speech"] = "Hey, look at me over here" if activity == "waving" else ""
            rows.append(row)
        pd.DataFrame(rows).to_csv(sub / "events.csv", index=False)
        meta = {
            "experiment": experiment,
            "rate_hz": RATE_HZ[experiment],
            "n_frames": FRAMES[experiment],
            "feature_names": [],
            "target_names": TARGETS[experiment],
        }
        (sub / "meta.json").write_text(json.dumps(meta))
    _manifest(folder, "schedule", "hand-made schedules")


def _stimuli(folder: Path, experiments: list[str]) -> None:
    """The facts of unrendered clips (``stimuli.render: false``): no video, no areas of interest to draw."""
    for experiment in experiments:
        sub = _experiment_dir(folder, experiment)
        size = (1920, 1080) if experiment == "screen" else (2880, 1440)
        meta = {
            "experiment": experiment,
            "rendered": False,
            "frames": FRAMES[experiment],
            "fps": RATE_HZ[experiment],
            "projection": "cylindrical" if experiment == "screen" else "equirectangular",
            "width_px": size[0],
            "height_px": size[1],
        }
        (sub / "clip.json").write_text(json.dumps(meta))
    _manifest(folder, "stimuli", "hand-made: no clips")


def _participants(folder: Path, experiments: list[str]) -> None:
    for experiment in experiments:
        sub = _experiment_dir(folder, experiment)
        people = pd.DataFrame(
            {
                "id": ["P01", "P02", "P03"],
                "sex": ["m", "f", "m"],
                "age_y": [24, 26, 25],
                "file": [f"raw/P0{k}.asc" for k in (1, 2, 3)],
                "source": "simulated",
                "onset_s": 0.0,
            }
        )
        people.to_csv(sub / PARTICIPANTS, index=False)
        qc = pd.DataFrame(
            {
                "participant": people["id"],
                "device": "eyelink" if experiment == "screen" else "quest",
                "samples_read": [30000, 30100, 29900],
                "samples_framed": 30000,
                "samples_blink": [300, 500, 200],
                "samples_missing": [10, 0, 5],
                "samples_offscreen": [100, 50, 20],
                "samples_valid": [29590, 29450, 29775],
                "frames": 720,
                "frames_no_gaze": [3, 8, 1],
                "frames_noise": [40, 35, 60],
                "frames_kept": [677, 677, 659],
            }
        )
        qc["kept_share"] = qc["frames_kept"] / qc["frames"]
        for target in TARGETS[experiment]:
            qc[f"label_{target}"] = qc["frames_kept"] // len(TARGETS[experiment])
        qc.to_csv(sub / QC, index=False)
    _manifest(folder, "participants", "hand-made participants")


def _train(folder: Path, experiments: list[str]) -> None:
    rows = []
    models = (
        ("network", "lstm", 0.6),
        ("network", "transformer", 0.59),
        ("oracle", "oracle", 0.7),
        ("baseline", "majority", 0.3),
        ("baseline", "mashaghi", 0.5),
    )
    for experiment in experiments:
        windows = [12, 24] if experiment == "screen" else [30]
        for window in windows:
            for kind, model, base in models:
                for split in ("train", "test"):
                    for k in (1, 2, 3):
                        mean = min(1.0, base + 0.15 * (k - 1) + (0.05 if split == "train" else 0))
                        rows.append(
                            {
                                "experiment": experiment,
                                "window": window,
                                "model": model,
                                "kind": kind,
                                "split": split,
                                "top_k": k,
                                "mean": mean,
                                "sd": 0.02,
                                "folds": 3,
                            }
                        )
    folder.mkdir(parents=True)
    pd.DataFrame(rows).to_csv(folder / SUMMARY_CSV, index=False)
    metrics = {
        "early_stopping": "validation",
        "early_stopping_note": "stopped on a validation split",
        "experiments": {
            e: {
                "predictor": {"architecture": "lstm", "window": 12 if e == "screen" else 30},
                "datasets": {
                    "12" if e == "screen" else "30": {"n_windows": 400, "n_samples": 2000, "compression_ratio": 5.0}
                },
            }
            for e in experiments
        },
    }
    (folder / METRICS_JSON).write_text(json.dumps(metrics))
    (folder / FIGURES).mkdir()
    for experiment in experiments:
        for kind in ("accuracy", "comparison"):
            figure, axes = plt.subplots(figsize=(3, 2))
            axes.plot([1, 2, 3], [0.6, 0.8, 0.93], marker="o")
            axes.set_title(f"{experiment} {kind}")
            figure.savefig(folder / FIGURES / f"{experiment}_{kind}.svg", format="svg")
            plt.close(figure)
    _manifest(folder, "train", "hand-made metrics")


def _robot(folder: Path) -> None:
    write_mp4(video_file(folder, "video_0a1b2c3d.mp4"))
    write_mp4(video_file(folder, "video_4e5f6a7b.mp4"), frames=60)
    (folder / BLINDING).write_text(json.dumps({"video_0a1b2c3d.mp4": "vr", "video_4e5f6a7b.mp4": "screen"}))
    _manifest(folder, "robot", "2 videos of 2 s")


def responses(experts: int, novices: int, seed: int = 0) -> pd.DataFrame:
    """The survey's long export for the paper's ten statements, with a knowledge effect."""
    rng = np.random.default_rng(seed)
    rows = []
    for group, count in (("expert", experts), ("novice", novices)):
        for k in range(count):
            code = f"{group[0].upper()}{k:02d}"
            level = rng.normal(0, 0.5)
            sequence = "AB" if k % 2 == 0 else "BA"
            for position, model in enumerate(("screen", "vr") if sequence == "AB" else ("vr", "screen"), start=1):
                for s in range(1, 11):
                    mean = 3.0 + level + (0.8 if group == "expert" else 0) + (0.3 if model == "vr" else 0)
                    rows.append(
                        {
                            "respondent": code,
                            "source": "simulate",
                            "knowledge": group,
                            "sequence": sequence,
                            "video_position": position,
                            "model": model,
                            "statement": f"s{s}",
                            "statement_position": s,
                            "score": int(np.clip(round(mean + rng.normal(0, 0.8)), 1, 5)),
                            "submitted_at": "2000-01-01T00:10:00+00:00",
                        }
                    )
    return pd.DataFrame(rows)


def small_plan(folder: Path, clmm: bool = True) -> Path:
    """The paper's plan with few simulated studies, for speed; without its CLMM where ``clmm`` is false.

    The CLMM and its likelihood-ratio tests are most of the analysis stage's time (about 18 of 21 s here):
    tests that do not look at them leave them out.
    """
    text = PAPER_PLAN.read_text()
    text = text.replace("simulations: 200", "simulations: 10")
    text = text.replace("[18, 36, 54, 72, 108, 144, 216, 288]", "[12, 36]")
    if not clmm:
        assert "  clmm:\n    crossed: true\n" in text
        text = text.replace("  clmm:\n    crossed: true\n", "")
    path = folder / "small_plan.yaml"
    path.write_text(text.replace("name: paper", "name: small"))
    return path


def make_run(
    root: Path,
    name: str = "handmade",
    experiments: tuple[str, ...] = ("screen", "vr"),
    experts: int = 4,
    novices: int = 8,
    seed: int = 0,
    clmm: bool = True,
    films: bool = False,
):
    """Write a protocol and its completed run (every stage but report) under ``root``; return the protocol.

    With ``films`` the survey's videos are two filmed sessions (``robot.films``, 320 x 240 MP4s of 2 s),
    imported by the real robot stage.
    """
    root.mkdir(parents=True, exist_ok=True)
    plan = small_plan(root, clmm=clmm)
    lines = [
        f"name: {name}",
        "description: A hand-made run for the report tests.",
        "seed: 3",
        "paths: {runs: runs, reports: reports}",
        "experiments:",
    ]
    lines += [f"  {e}: {{}}" for e in experiments]
    lines += [
        "survey:",
        f"  respondents: {{experts: {experts}, novices: {novices}}}",
        "analysis:",
        f"  plan: {plan.name}",
    ]
    if films:
        for condition, width in (("screen", 320), ("vr", 336)):
            write_mp4(root / "takes" / f"{condition}_take.mp4", width=width, height=240)
        videos = "{screen: takes/screen_take.mp4, vr: takes/vr_take.mp4}"
        lines += ["robot:", "  duration_s: 2", "  films:", f"    videos: {videos}"]
    path = root / f"{name}.yaml"
    path.write_text("\n".join(lines) + "\n")
    protocol = load_protocol(path)
    _schedule(stage_dir(protocol, "schedule"), list(experiments))
    _stimuli(stage_dir(protocol, "stimuli"), list(experiments))
    _participants(stage_dir(protocol, "participants"), list(experiments))
    _manifest(stage_dir(protocol, "dataset"), "dataset", "hand-made windows")
    _train(stage_dir(protocol, "train"), list(experiments))
    if films:
        run_protocol(protocol, only="robot", progress=Progress(quiet=True))
    else:
        _robot(stage_dir(protocol, "robot"))
    survey = stage_dir(protocol, "survey")
    survey.mkdir(parents=True)
    responses(experts, novices, seed).to_csv(responses_file(survey), index=False)
    _manifest(survey, "survey", f"{experts + novices} respondents")
    run_protocol(protocol, only="analysis", progress=Progress(quiet=True))
    return protocol
