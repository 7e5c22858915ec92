"""Where a run's time went: every stage, and the train stage's jobs by kind, for one run or two side by side.

The issue's reference: ``study run protocols/paper.yaml`` from an empty run
folder took 46 min 47 s on this 2-core machine; the target is at most 25 min
with the same method (models, batch size, learning rate, stopping rule and
patience, no fewer epochs) and 10-fold means within 1 point.

Run::

    .venv/bin/python benchmarks/train_breakdown.py runs/paper                  # one run
    .venv/bin/python benchmarks/train_breakdown.py BEFORE/runs/paper runs/paper  # before and after

It reads only what a run writes (each stage's ``manifest.json``, the train
stage's ``metrics.json`` and the job timings its manifest keeps), so it can
look at runs made by other versions of ``study``. Idle cores are the stage's
wall time times its workers less the CPU time its jobs used. The accuracy
table is the 10-fold mean test top-1 of every network and baseline; the
largest difference between the two runs is printed under it.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

STAGES = ("schedule", "participants", "dataset", "train", "robot", "survey", "analysis", "report")


def _manifest(run: Path, stage: str) -> dict | None:
    path = run / stage / "manifest.json"
    return json.loads(path.read_text()) if path.is_file() else None


def _kind(label: str) -> str:
    """A job's group: ``screen transformer w48``, ``screen baselines w48`` or ``screen final``."""
    label = re.sub(r" fold \d+$", "", label)
    return re.sub(r" (lstm|transformer) w\d+ final$", r" final (\1)", label)


def breakdown(run: Path) -> dict:
    """Stage seconds, the train jobs by group, idle core-seconds and the accuracy table of one run folder."""
    stages = {}
    for stage in STAGES:
        manifest = _manifest(run, stage)
        if manifest is not None:
            stages[stage] = manifest["seconds"]
    train = _manifest(run, "train")
    if train is None:
        raise SystemExit(f"{run}: no train stage manifest (has the run finished its train stage?)")
    provenance = train.get("provenance", {})
    jobs = provenance.get("jobs", {}).get("each", [])
    workers = int(provenance.get("engine", {}).get("workers") or 1)
    metrics = json.loads((run / "train" / "metrics.json").read_text())
    epochs = {}
    for record in metrics["runs"]:
        fold = "final" if record["fold"] < 0 else f"fold {record['fold'] + 1}"
        epochs[f"{record['experiment']} {record['architecture']} w{record['window']} {fold}"] = record["epochs"]
    for experiment, info in metrics["experiments"].items():
        predictor = info["predictor"]
        if predictor.get("source") == "retrain":
            epochs[f"{experiment} {predictor['architecture']} w{predictor['window']} final"] = predictor["epochs"]
    groups: dict[str, dict[str, float]] = defaultdict(lambda: {"jobs": 0, "epochs": 0, "wall": 0.0, "cpu": 0.0})
    for job in jobs:
        group = groups[_kind(job["label"])]
        group["jobs"] += 1
        group["epochs"] += epochs.get(job["label"], 0)
        group["wall"] += job["wall_s"]
        group["cpu"] += job["cpu_s"]
    accuracy = {
        f"{row['experiment']} {row['model']} w{row['window']}": row["mean"]
        for row in metrics["summary"]
        if row["split"] == "test" and row["top_k"] == 1 and row["kind"] in ("network", "baseline")
    }
    idle = train["seconds"] * workers - sum(job["cpu_s"] for job in jobs)
    return {"stages": stages, "groups": dict(groups), "workers": workers, "idle": idle, "accuracy": accuracy}


def _minutes(seconds: float) -> str:
    return f"{int(seconds // 60)} min {seconds % 60:04.1f} s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="one run folder, or the before and the after run folders")
    args = parser.parse_args(argv)
    if len(args.runs) > 2:
        parser.error("give one or two run folders")
    found = [breakdown(run) for run in args.runs]
    names = ["before", "after"] if len(found) == 2 else ["run"]
    ratio = len(found) == 2

    print("Stage seconds" + (" (before, after, before/after)" if ratio else ""))
    for stage in STAGES:
        values = [f.get("stages", {}).get(stage) for f in found]
        if all(v is None for v in values):
            continue
        cells = [f"{v:9.1f}" if v is not None else "        -" for v in values]
        if ratio and None not in values and values[1]:
            cells.append(f"{values[0] / values[1]:6.2f}x")
        print(f"  {stage:<13}" + " ".join(cells))
    totals = [sum(f["stages"].values()) for f in found]
    print(f"  {'total':<13}" + " ".join(f"{t:9.1f}" for t in totals), end="")
    print(f" {totals[0] / totals[1]:6.2f}x" if ratio and totals[1] else "")
    print(
        "  " + "; ".join(f"{n} {_minutes(t)}" for n, t in zip(names, totals, strict=True)),
        "(reference 46 min 47 s, target 25 min)",
    )

    print("\nTrain jobs by kind: jobs, epochs, wall s, CPU s, CPU s per epoch" + (" | after" if ratio else ""))
    kinds = sorted(set().union(*(f["groups"] for f in found)))
    for kind in kinds:
        cells = []
        for f in found:
            g = f["groups"].get(kind)
            if g is None:
                cells.append(f"{'-':>36}")
                continue
            per_epoch = g["cpu"] / g["epochs"] if g["epochs"] else float("nan")
            cells.append(f"{g['jobs']:4d} {g['epochs']:6d} {g['wall']:8.1f} {g['cpu']:8.1f} {per_epoch:7.2f}")
        print(f"  {kind:<30}" + " | ".join(cells))
    for name, f in zip(names, found, strict=True):
        cpu = sum(g["cpu"] for g in f["groups"].values())
        print(f"  {name}: {f['workers']} workers, jobs' CPU {cpu:.0f} s, idle core-seconds {f['idle']:.0f}")

    print("\n10-fold mean test top-1 (%)" + (" before, after, after - before" if ratio else ""))
    largest = 0.0
    for model in sorted(set().union(*(f["accuracy"] for f in found))):
        values = [f["accuracy"].get(model) for f in found]
        cells = [f"{100 * v:6.2f}" if v is not None else "     -" for v in values]
        if ratio and None not in values:
            difference = 100 * (values[1] - values[0])
            largest = max(largest, abs(difference))
            cells.append(f"{difference:+6.2f}")
        print(f"  {model:<28}" + " ".join(cells))
    if ratio:
        print(f"  largest difference {largest:.2f} points (the issue allows 1 point)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
