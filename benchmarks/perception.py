"""Perception measured against the schedule's truth (issue 25), on the demo and the paper schedules.

For each experiment's schedule: the stimuli's people (``study.stimuli.scene.people_track``),
posed, seen by the simulated sensor (``study.perception.simulate``: the default
sensor model, ``robot.perception.sensors.simulation``, the documented range and field of view), heard by the
simulated array in a reverberant room, and perceived (``study.perception.chain``). Printed:

* per feature, precision, recall and F1 against the schedule's own features, over every present
  person-frame ("all") and over those inside the sensor's documented view ("in view"), and the
  share of present person-frames in view;
* direction-of-arrival error (median and 90th percentile, degrees) on frames where one person
  talks, and talker accuracy (the perceived talkers are exactly the true one);
* the cost of perception per sensor frame (p50, p99, ms) beside the 41.7 ms frame budget.

Targets (issue 25): F1 >= 0.9 per action, DOA median <= 10 deg, p99 <= 10 ms.

The sensor's set-up is the benchmark's: a Kinect v2 (the paper's) 1.2 m behind the robot and
1.0 m up, facing forward (one Kinect v2 at the robot sees only +-35 deg; the layouts put people
at +-60 deg), and a ReSpeaker 4-mic array on the robot's head. ``--sensor`` and ``--array`` pick
others.

Run: ``.venv/bin/python benchmarks/perception.py [--protocol protocols/demo.yaml] [--paper]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from study.people.pose import pose_people
from study.perception.chain import Perception, perceive_session
from study.perception.config import PerceptionConfig, SensorPose
from study.perception.joints import JOINT_SETS
from study.perception.simulate import simulate_bodies, simulate_voices
from study.protocol import load_protocol
from study.schedule import ScreenScheduleConfig, VRScheduleConfig, build_schedule
from study.seeds import make_rng
from study.stimuli.scene import box_centre_m, people_track

FRAME_BUDGET_S = 1 / 24
TARGET_F1 = 0.9
TARGET_DOA_DEG = 10.0
TARGET_P99_S = 0.010
CHARACTERISTICS = {
    2: "moving sideways",
    3: "moving fwd/back",
    4: "waving",
    5: "arms crossed",
    6: "conversing",
    7: "entering/leaving",
    8: "pointing",
}
MOVEMENTS = {1: "entering slowly", 2: "entering fast", 3: "leaving slowly", 4: "leaving fast"}


def _setup(sensor: str, array: str) -> PerceptionConfig:
    config = PerceptionConfig(sensor=sensor, pose=SensorPose(position_m=(-1.2, 0.0, 1.0)))
    sound = config.sound.model_copy(update={"array": array, "pose": SensorPose(position_m=(0.0, 0.0, 0.5))})
    return config.model_copy(update={"sound": sound})


def _eye_height(section) -> float:
    """Where people look when they look at the viewer: the screen camera's or the VR viewer's eyes."""
    if hasattr(section.schedule, "eye_height_m"):
        return float(section.schedule.eye_height_m)
    return float(section.stimuli.eye_height_m)


def _prf(truth: np.ndarray, found: np.ndarray) -> tuple[float, float, float, int]:
    tp = int(np.sum(truth & found))
    fp = int(np.sum(~truth & found))
    fn = int(np.sum(truth & ~found))
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan")
    return precision, recall, f1, int(truth.sum())


def evaluate(name: str, schedule, schedule_config, eye_height_m: float, config: PerceptionConfig, seed: int) -> dict:
    rng = make_rng(seed, "perception-benchmark", name)
    box = box_centre_m(schedule_config) if schedule.experiment == "screen" else None
    track = people_track(schedule, eye_height_m, box)
    began = time.perf_counter()
    poses = pose_people(track)
    simulated = simulate_bodies(track, poses, JOINT_SETS[config.sensor], config.pose, config.simulation, rng)
    bodies_s = time.perf_counter() - began
    began = time.perf_counter()
    audio = (
        config.sound.sample_rate_hz,
        simulate_voices(track, simulated.heads_m, config.sound, config.simulation, rng),
    )
    audio_s = time.perf_counter() - began
    perceived = perceive_session(simulated.frames, config, schedule.rate_hz, audio)

    n_t, n_p = schedule.features.shape[:2]
    names = schedule.feature_names
    column = {n: k for k, n in enumerate(names)}
    truth = schedule.features
    present = truth[..., column["presence"]] > 0
    found = {key: np.zeros((n_t, n_p), dtype=bool) for key in ("presence", "talking", "waving", "pointing", "pointed")}
    found_code = np.zeros((n_t, n_p), dtype=int)
    distance_error = []
    direction_error = []
    talker_hits = []
    chain = Perception(config, audio)
    for frame in perceived:
        k = int(round(frame.t * schedule.rate_hz))
        if not 0 <= k < n_t:
            continue
        for percept in frame.percepts:
            p = simulated.owner[percept.id]
            if found["presence"][k, p]:
                continue
            found["presence"][k, p] = True
            found["talking"][k, p] = percept.talking
            found["waving"][k, p] = percept.waving
            found["pointing"][k, p] = percept.pointing
            found["pointed"][k, p] = percept.pointed_at_by > 0
            found_code[k, p] = percept.movement if schedule.experiment == "screen" else percept.characteristic
            if present[k, p]:
                distance_error.append(abs(percept.distance_m - truth[k, p, column["distance_m"]]))
        talkers = np.flatnonzero(present[k] & (truth[k, :, column["talking"]] > 0) & simulated.in_view[k])
        if len(talkers) == 1:
            p = int(talkers[0])
            heard = {str(q): simulated.heads_m[k, q] for q in range(n_p)}
            true_direction = chain.body_directions_deg(
                [str(p)], np.array([[heard[str(p)]] * len(chain.joint_set.joints)])
            )[str(p)]
            if frame.direction_deg is not None:
                direction_error.append(abs((frame.direction_deg - true_direction + 180) % 360 - 180))
            ids = {percept.id for percept in frame.percepts if percept.talking}
            talker_hits.append({simulated.owner[i] for i in ids} == {p})

    view = simulated.in_view
    rows = []

    def row(label: str, true: np.ndarray, got: np.ndarray) -> None:
        all_ = _prf(true & present, got)
        inside = _prf(true & present & view, got & view)
        rows.append((label, all_, inside))

    row("presence", present, found["presence"])
    row("talking", truth[..., column["talking"]] > 0, found["talking"])
    if schedule.experiment == "screen":
        row("waving", truth[..., column["waving"]] > 0, found["waving"])
        row("pointing", truth[..., column["pointing"]] > 0, found["pointing"])
        for code, label in MOVEMENTS.items():
            row(label, truth[..., column["movement"]] == code, found_code == code)
    else:
        row("pointed at", truth[..., column["pointed_at_by"]] > 0, found["pointed"])
        for code, label in CHARACTERISTICS.items():
            row(label, truth[..., column["characteristic"]] == code, found_code == code)
    # Each sensor frame once (a resampled frame repeats its sensor frame's cost).
    unique = list({f.source_t: f for f in perceived}.values())
    costs = np.array([f.cost_s for f in unique])
    sound_costs = np.array([f.sound_s for f in unique])
    return {
        "rows": rows,
        "in_view": float(view[present].mean()),
        "distance_m": float(np.median(distance_error)) if distance_error else float("nan"),
        "doa": np.array(direction_error),
        "talker": float(np.mean(talker_hits)) if talker_hits else float("nan"),
        "talker_frames": len(talker_hits),
        "costs": costs,
        "sound_costs": sound_costs,
        "frames": n_t,
        "simulate_s": (bodies_s, audio_s),
    }


def report(label: str, result: dict) -> None:
    print(
        f"\n== {label}: {result['frames']} frames, {result['in_view']:.1%} of present person-frames in view; "
        f"simulation {result['simulate_s'][0]:.1f} s bodies, {result['simulate_s'][1]:.1f} s audio"
    )
    print(
        f"{'feature':<18} {'n':>6} | {'P all':>6} {'R all':>6} {'F1 all':>6} | {'P view':>6} {'R view':>6} "
        f"{'F1 view':>7} {'/0.9':>5}"
    )
    for name, (p, r, f, n), (pv, rv, fv, _) in result["rows"]:
        print(f"{name:<18} {n:>6} | {p:6.3f} {r:6.3f} {f:6.3f} | {pv:6.3f} {rv:6.3f} {fv:7.3f} {fv / TARGET_F1:5.2f}")
    doa = result["doa"]
    if doa.size:
        median, p90 = np.median(doa), np.percentile(doa, 90)
        print(
            f"DOA error: median {median:.1f} deg (target {TARGET_DOA_DEG:g}: ratio {median / TARGET_DOA_DEG:.2f}), "
            f"p90 {p90:.1f} deg, over {doa.size} frames with one talker and speech heard"
        )
    print(f"talker accuracy: {result['talker']:.3f} over {result['talker_frames']} frames with one talker in view")
    print(f"floor distance error: median {result['distance_m']:.3f} m")
    costs = result["costs"] * 1e3
    p50, p99 = np.percentile(costs, 50), np.percentile(costs, 99)
    print(
        f"cost per frame: p50 {p50:.2f} ms, p99 {p99:.2f} ms (target 10 ms: ratio {p99 / 10:.2f}; "
        f"frame budget {FRAME_BUDGET_S * 1e3:.1f} ms: ratio {p99 / (FRAME_BUDGET_S * 1e3):.2f})"
    )
    sound = result["sound_costs"] * 1e3
    print(
        f"  of which sound (VAD, DOA, talker): p50 {np.percentile(sound, 50):.2f} ms, "
        f"p99 {np.percentile(sound, 99):.2f} ms; bodies: p50 {np.percentile(costs - sound, 50):.2f} ms, "
        f"p99 {np.percentile(costs - sound, 99):.2f} ms; load average {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", type=Path, default=Path("protocols/demo.yaml"))
    parser.add_argument("--paper", action="store_true", help="also the paper's full schedules (15360 + 15000 frames)")
    parser.add_argument("--sensor", default="kinect_v2", choices=sorted(JOINT_SETS))
    parser.add_argument("--array", default="respeaker_4mic")
    args = parser.parse_args(argv)
    protocol = load_protocol(args.protocol)
    config = _setup(args.sensor, args.array)
    print(
        f"sensor {args.sensor} at {config.pose.position_m}, array {args.array} at {config.sound.pose.position_m}; "
        f"sensor model {config.simulation.model_dump()}"
    )
    for experiment in ("screen", "vr"):
        section = getattr(protocol.experiments, experiment)
        schedule = build_schedule(experiment, section.schedule, protocol.seed)
        eye = _eye_height(section)
        result = evaluate(experiment, schedule, section.schedule, eye, config, protocol.seed)
        report(f"{protocol.name} {experiment}", result)
    if args.paper:
        for experiment, schedule_config in (("screen", ScreenScheduleConfig()), ("vr", VRScheduleConfig())):
            schedule = build_schedule(experiment, schedule_config, 20240601)
            eye = _eye_height(getattr(protocol.experiments, experiment))
            report(f"paper {experiment}", evaluate(experiment, schedule, schedule_config, eye, config, 20240601))
    return 0


if __name__ == "__main__":
    sys.exit(main())
