"""Peak memory of building the paper's full training datasets (issue 3: within 2 GB).

Builds the paper's schedules (15360 screen frames, 15000 VR steps), gives 15
participants labels on every frame with 5% excluded, and builds and saves the
datasets for windows 12, 24, 48 (screen) and 30 (VR). For each it prints the
tracemalloc peak of the build and save next to the 2 GB budget and next to the
size the per-sample copy (one float32 window per sample) would take, as ratios;
then the process's peak resident set size.

Run: ``.venv/bin/python benchmarks/dataset_memory.py``
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from study.dataset import build_dataset
from study.schedule import ScreenScheduleConfig, VRScheduleConfig, build_schedule

BUDGET_BYTES = 2 * 1024**3
N_PARTICIPANTS = 15


def main() -> int:
    schedules = {
        "screen": build_schedule("screen", ScreenScheduleConfig(), 20240601),
        "vr": build_schedule("vr", VRScheduleConfig(), 20240601),
    }
    windows = {"screen": (12, 24, 48), "vr": (30,)}
    ids = [f"P{k:02d}" for k in range(1, N_PARTICIPANTS + 1)]
    rng = np.random.default_rng(0)
    print(
        f"{'dataset':<11} {'samples':>9} {'unique':>7} {'ratio':>6} {'peak MiB':>9} {'/ 2 GiB':>8} "
        f"{'per-sample MiB':>15} {'peak / per-sample':>18} {'seconds':>8}"
    )
    worst = 0
    with tempfile.TemporaryDirectory() as folder:
        for name, schedule in schedules.items():
            n_classes = len(schedule.target_names)
            labels = rng.integers(0, n_classes, (N_PARTICIPANTS, schedule.n_frames)).astype(np.int8)
            labels[rng.random(labels.shape) < 0.05] = -1
            for window in windows[name]:
                tracemalloc.start()
                start = time.perf_counter()
                dataset = build_dataset(schedule, labels, window, ids)
                dataset.save(Path(folder) / f"{name}_w{window}.npz")
                seconds = time.perf_counter() - start
                _, peak = tracemalloc.get_traced_memory()
                tracemalloc.stop()
                worst = max(worst, peak)
                per_sample = dataset.n_samples * window * dataset.frames.shape[1] * 4
                print(
                    f"{name + '_w' + str(window):<11} {dataset.n_samples:>9,} {dataset.n_unique:>7,} "
                    f"{dataset.compression_ratio:>5.1f}x {peak / 2**20:>9.1f} {peak / BUDGET_BYTES:>8.4f} "
                    f"{per_sample / 2**20:>15.1f} {peak / per_sample:>18.4f} {seconds:>8.2f}"
                )
                del dataset
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    print(
        f"largest tracemalloc peak {worst / 2**20:.1f} MiB = {worst / BUDGET_BYTES:.4f} x the 2 GiB budget; "
        f"process peak RSS (schedules, labels, interpreter included) {rss / 2**20:.1f} MiB = "
        f"{rss / BUDGET_BYTES:.3f} x budget"
    )
    return 0 if max(worst, rss) < BUDGET_BYTES else 1


if __name__ == "__main__":
    sys.exit(main())
