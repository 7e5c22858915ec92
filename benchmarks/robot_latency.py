"""Per-frame latency of ``study robot live`` through the CLI's own loop, p50, p99 and the worst frame.

Each exported predictor runs :func:`study.commands.robot.live` (the command's own code: the
track recording read on its clock, features, predictor, controller, ``ALMotion.setAngles`` and
``getAngles`` over LibQi, the decision log) against the tests' LibQi stand-in Nao
(``tests/robot/_robot_qi.py``) on 127.0.0.1, over ``--frames`` frames (default 1,000); the
figures are the log's ``latency_ms`` (from the tick to the command sent). Beside them the
frame budget (41.7 ms at 24 fps, 40 ms at 25) and the issue's target, no frame over 100 ms, as
ratios. Each session runs in a fresh process, as the command does. A second row per predictor
runs the same loop without the garbage collector frozen (``study.robot.live._gc_frozen`` off);
beside each row the time of every oldest-generation collection inside the loop: the cause of the
0.4-1.0 s frames of issue 26.

Run::

    .venv/bin/python benchmarks/robot_latency.py [--train runs/paper/train] [--frames 1000] [--realtime]

``--train`` is a train stage's folder (default: the paper protocol's); without trained
predictors, networks of the paper's shapes with random weights are exported to a temporary
folder (latency does not depend on the weights). Without ``--realtime`` the recording is
played as fast as the loop goes (its latency per frame is the same; 1,000 frames take
seconds rather than 40 s).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests" / "robot"))

from train_latency import predictor_paths  # noqa: E402

import study.robot.live as live_module  # noqa: E402
import study.robot.tracks as tracks_module  # noqa: E402
from study.commands.robot import DECISIONS_CSV, Feed, live  # noqa: E402
from study.train.predictor import GazePredictor  # noqa: E402

from _robot_qi import FakeNao  # noqa: E402

TARGET_WORST_MS = 100.0
"""Issue 26: no frame over 100 ms."""


def track_lines(n: int, rate_hz: float, rng: np.random.Generator) -> list[str]:
    """Three people who drift, talk and wave now and then; one of them leaves and comes back."""
    lines = []
    for i in range(n):
        people = []
        for k, home in enumerate((-40.0, 5.0, 45.0)):
            if k == 2 and (i // 120) % 3 == 2:
                continue  # away for a while: slots free and fill again
            people.append(
                {
                    "id": str(k + (10 * (i // 360) if k == 2 else 0)),
                    "angle_deg": round(home + 5 * np.sin(i / 50 + k), 3),
                    "distance_m": 1.5 + 0.3 * k,
                    "talking": bool(rng.random() < 0.2),
                    "waving": bool(((i + 40 * k) // 60) % 4 == 1),
                }
            )
        lines.append(json.dumps({"t": round(i / rate_hz, 4), "people": people}))
    return lines


def protocol_for(folder: Path, predictor: Path, experiment: str) -> Path:
    """A protocol whose train stage holds ``predictor``."""
    path = folder / "protocols" / f"bench_{experiment}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"name: bench_{experiment}\nseed: 1\nexperiments:\n  {experiment}: {{}}\n")
    target = folder / "runs" / f"bench_{experiment}" / "train" / "predictors" / f"{experiment}.pt"
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(predictor, target)
    return path


def run(protocol: Path, experiment: str, tracks: Path, out: Path, realtime: bool, frozen: bool) -> dict:
    """One session in this process: the log's latencies and the oldest-generation collections inside the loop."""
    collections: list[tuple[float, float]] = []
    started: list[float] = []

    def watch(phase: str, info: dict) -> None:
        if info["generation"] != 2:
            return
        if phase == "start":
            started.append(time.perf_counter())
        elif started:
            begin = started.pop()
            collections.append((begin, time.perf_counter()))

    loop_start: list[float] = []
    original_clock_start = tracks_module.TrackSource.start

    def start(self, start_s, period_s, clock=time.perf_counter):  # the loop's clock starts here
        loop_start.append(start_s)
        return original_clock_start(self, start_s, period_s, clock)

    original = live_module._gc_frozen
    if not frozen:
        live_module._gc_frozen = contextlib.nullcontext  # type: ignore[assignment]
    tracks_module.TrackSource.start = start  # type: ignore[method-assign]
    nao = FakeNao()
    gc.callbacks.append(watch)
    try:
        live(protocol, nao.url, Feed(tracks=str(tracks)), out=out, condition=experiment, realtime=realtime)
    finally:
        gc.callbacks.remove(watch)
        live_module._gc_frozen = original
        tracks_module.TrackSource.start = original_clock_start  # type: ignore[method-assign]
        nao.close()
    latency = pd.read_csv(out / DECISIONS_CSV)["latency_ms"].to_numpy()
    inside = [1e3 * (end - begin) for begin, end in collections if begin >= loop_start[0]]
    return {"latency_ms": latency.tolist(), "collections_ms": inside}


def _one(args: argparse.Namespace) -> int:
    """The child: one session, its figures as one JSON line on standard output."""
    predictor = GazePredictor.load(args.one)
    folder = Path(args.folder)
    tracks = folder / f"{predictor.experiment}.jsonl"
    protocol = protocol_for(folder / args.one.stem, args.one, predictor.experiment)
    out = folder / f"out_{args.one.stem}_{args.gc}"
    result = run(protocol, predictor.experiment, tracks, out, args.realtime, args.gc == "frozen")
    print(json.dumps(result))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, default=None, help="a train stage's folder (default: the paper's)")
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--realtime", action="store_true", help="keep the predictor's frame rate")
    parser.add_argument("--one", type=Path, help=argparse.SUPPRESS)  # the child process: one predictor
    parser.add_argument("--gc", choices=("frozen", "on"), help=argparse.SUPPRESS)
    parser.add_argument("--folder", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one is not None:
        return _one(args)
    temporary = tempfile.TemporaryDirectory()
    folder = Path(temporary.name)
    paths = predictor_paths(args.train, folder / "random")
    print(
        f"\nper frame, ms, {args.frames} frames through study robot live's loop to the LibQi stand-in Nao "
        f"({'real time' if args.realtime else 'as fast as it goes'}); target: no frame over {TARGET_WORST_MS:g} ms\n"
    )
    print(
        f"{'predictor':26}{'gc':>8}{'p50':>8}{'p99':>8}{'worst':>9}{'>100ms':>8}{'budget':>8}"
        f"{'worst/100':>11}  gen-2 collections in the session (ms)"
    )
    try:
        for path in paths:
            predictor = GazePredictor.load(path)
            experiment = predictor.experiment
            rate = 24.0 if experiment == "screen" else 25.0
            tracks = folder / f"{experiment}.jsonl"
            tracks.write_text("\n".join(track_lines(args.frames, rate, np.random.default_rng(0))) + "\n")
            label = f"{experiment} {predictor.architecture} w{predictor.window}"
            for mode in ("frozen", "on"):
                # A fresh process per session, as the command runs: its heap and its collector's counts.
                command = [sys.executable, __file__, "--one", str(path), "--gc", mode, "--folder", str(folder)]
                command += ["--realtime"] if args.realtime else []
                child = subprocess.run(command, capture_output=True, text=True, check=True)
                result = json.loads(child.stdout.strip().splitlines()[-1])
                latency = np.array(result["latency_ms"])
                p50, p99 = np.percentile(latency, [50, 99])
                worst = latency.max()
                over = int((latency > TARGET_WORST_MS).sum())
                collections = ", ".join(f"{p:.0f}" for p in result["collections_ms"]) or "none"
                print(
                    f"{label:26}{mode:>8}{p50:8.2f}{p99:8.2f}{worst:9.2f}{over:8d}"
                    f"{1000 / rate:8.1f}{worst / TARGET_WORST_MS:11.3f}  {collections}"
                )
    finally:
        temporary.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
