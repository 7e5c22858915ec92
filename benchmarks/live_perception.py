"""Per-frame cost of ``study robot live --perception``: perception, predictor and head in the CLI's own loop.

Each exported predictor runs :func:`study.commands.robot.live` with ``--perception`` (a bodies
recording at 30 Hz, Kinect v2's rate, with the protocol's microphone array's recording:
``--audio``) against the tests' LibQi stand-in Nao (``tests/robot/_robot_qi.py``) on
127.0.0.1. Two people of ``tests/_perception_skeleton.py`` stand in the Kinect's view; one waves
from 1 s on, the other talks throughout (heard in a reverberant room, ``study.perception.
simulate_audio``). Printed per predictor: the decision log's ``latency_ms`` (from the tick to
the command sent: every sensor frame due at that tick perceived, the features, the predictor,
``setAngles`` and ``getAngles`` over LibQi), p50, p99 and the worst, beside the frame budget
(41.7 ms at 24 fps, 40 ms at 25) as a ratio; and ``percepts.jsonl``'s ``perception_ms`` (the
chain on the frame used), p50 and p99, beside the issue's target for perception plus predictor
(p99 at most 10 ms).

Run::

    .venv/bin/python benchmarks/live_perception.py [--train runs/paper/train] [--seconds 20]

Without trained predictors, networks of the paper's shapes with random weights are exported
(the cost does not depend on the weights). The recording is played as fast as the loop goes,
on its own clock (the cost per frame is the same as in real time).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "robot"))

from robot_latency import protocol_for  # noqa: E402
from train_latency import predictor_paths  # noqa: E402

from study.commands.robot import DECISIONS_CSV, Feed, live  # noqa: E402
from study.protocol import load_protocol  # noqa: E402
from study.robot.live import PERCEPTS_JSONL  # noqa: E402
from study.train.predictor import GazePredictor  # noqa: E402

from _perception_skeleton import write_array_recording, write_bodies  # noqa: E402
from _robot_qi import FakeNao  # noqa: E402

SENSOR_HZ = 30.0
"""Kinect v2's frame rate: the loop perceives about 1.25 sensor frames per 24 fps tick."""
TARGET_P99_MS = 10.0
"""Issue 25: perception plus predictor, p99 at most 10 ms."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, default=None, help="a train stage's folder (default: the paper's)")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of the recording")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        paths = predictor_paths(args.train, folder / "random")
        print(
            f"\nper frame, ms, {args.seconds:g} s of bodies at {SENSOR_HZ:g} Hz and the array's audio through "
            f"study robot live --perception to the LibQi stand-in Nao (as fast as it goes)\n"
        )
        print(
            f"{'predictor':26}{'frames':>7}{'dropped':>8}{'lat p50':>9}{'lat p99':>9}{'worst':>8}{'budget':>8}"
            f"{'p99/budget':>11}{'perc p50':>10}{'perc p99':>10}{'p99/10ms':>10}"
        )
        for path in paths:
            predictor = GazePredictor.load(path)
            experiment = predictor.experiment
            protocol = protocol_for(folder / path.stem, path, experiment)
            pose = load_protocol(protocol).robot.perception.sensors.pose
            bodies = write_bodies(folder / f"{path.stem}.jsonl", pose, int(args.seconds * SENSOR_HZ), SENSOR_HZ)
            sound = load_protocol(protocol).robot.perception.sensors.sound
            audio = write_array_recording(folder / f"{path.stem}.wav", sound, args.seconds)
            out = folder / f"out_{path.stem}"
            nao = FakeNao()
            try:
                feed = Feed(perception=str(bodies), audio=str(audio))
                live(protocol, nao.url, feed, out=out, condition=experiment, realtime=False)
            finally:
                nao.close()
            log = pd.read_csv(out / DECISIONS_CSV)
            perception = np.array([json.loads(line)["perception_ms"] for line in open(out / PERCEPTS_JSONL)])
            latency = log["latency_ms"].to_numpy()
            p50, p99 = np.percentile(latency, [50, 99])
            budget = 1000 / (24.0 if experiment == "screen" else 25.0)
            q50, q99 = np.percentile(perception, [50, 99])
            label = f"{experiment} {predictor.architecture} w{predictor.window}"
            print(
                f"{label:26}{len(log):7d}{int(log['dropped'].sum()):8d}{p50:9.2f}{p99:9.2f}{latency.max():8.2f}"
                f"{budget:8.1f}{p99 / budget:11.3f}{q50:10.2f}{q99:10.2f}{q99 / TARGET_P99_MS:10.3f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
