"""Benchmark: read and frame one participant's 10-minute 1000 Hz EyeLink recording.

Times, on the same ASC file (22.6 MB, 602,000 samples, 14,400 VFRAME messages):

* ``study.ingest.read_eyelink`` + ``bin_to_frames`` (frame-sync messages kept, 24 fps frames out),
* MNE-Python's ``mne.io.read_raw_eyelink`` (it drops every ``!V`` message, so it cannot frame),
* pymovements' ASC reader (``pymovements.gaze.from_asc``), when installed,

and prints the best of several interleaved runs of each, in wall-clock and CPU seconds, with the
ratios and the load average. Target (issue 11): study at least 20 times faster than MNE. Run with
``.venv/bin/python benchmarks/ingest_eyelink.py`` (the references need the ``bench`` extra:
``pip install mne pymovements``).

The file is written the way the participants stage writes a simulated participant: the screen
schedule (``study.schedule``), one simulated participant watching it
(``study.participants.simulate_participant``: the attention model, the eye-movement simulator
and the ASC writer ``study.participants.asc.write_asc``).
"""

from __future__ import annotations

import argparse
import gc
import os
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from study.ingest import bin_to_frames, read_eyelink

DURATION_S = 600.0
FPS = 24.0
OURS = "study.ingest read_eyelink + bin_to_frames"


def write_participant(path: Path, duration_s: float = DURATION_S, seed: int = 3) -> int:
    """Write one simulated participant's recording of a ``duration_s`` screen stimulus; returns its frames."""
    from study.participants import ScreenParticipantsConfig, simulate_participant, target_tracks
    from study.schedule import ScreenScheduleConfig, build_schedule

    # The paper's 128 scenarios (640 s) cut to the stimulus length.
    schedule = build_schedule("screen", ScreenScheduleConfig(n_frames=int(round(duration_s * FPS))), seed)
    simulate_participant(
        schedule, target_tracks(schedule), ScreenParticipantsConfig(), np.random.default_rng(seed), path, "P01"
    )
    return schedule.n_frames


def _references(path: Path) -> dict[str, Callable[[], object]]:
    readers: dict[str, Callable[[], object]] = {}
    try:
        import mne

        mne.set_log_level("ERROR")
        readers[f"mne {mne.__version__} io.read_raw_eyelink"] = lambda: mne.io.read_raw_eyelink(path)
    except ImportError:
        print("mne is not installed (pip install mne)")
    try:
        import pymovements as pm

        readers[f"pymovements {pm.__version__} gaze.from_asc"] = lambda: pm.gaze.from_asc(path)
    except ImportError:
        print("pymovements is not installed (pip install pymovements)")
    return readers


def _best_times(readers: dict[str, Callable[[], object]], repeats: int) -> tuple[dict, dict, dict]:
    """Best wall-clock and CPU seconds of each reader, runs interleaved, and each reader's last result.

    Interleaving makes a busy machine slow every reader alike; CPU seconds (this process only) are
    printed as well, since a shared machine inflates wall-clock seconds.
    """
    seconds = dict.fromkeys(readers, float("inf"))
    cpu_seconds = dict.fromkeys(readers, float("inf"))
    results: dict[str, object] = {}
    for _ in range(repeats):
        for name, function in readers.items():
            results.pop(name, None)  # each run starts without its previous result in memory
            gc.collect()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                start, start_cpu = time.perf_counter(), time.process_time()
                results[name] = function()
                seconds[name] = min(seconds[name], time.perf_counter() - start)
                cpu_seconds[name] = min(cpu_seconds[name], time.process_time() - start_cpu)
    return seconds, cpu_seconds, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="best of this many runs per reader (runs interleaved)")
    parser.add_argument("--duration-s", type=float, default=DURATION_S, help="stimulus length (default 10 minutes)")
    parser.add_argument("--skip-references", action="store_true", help="time study.ingest only")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "P01.asc"
        n_frames = write_participant(path, args.duration_s)

        def ours() -> tuple[object, object]:
            recording = read_eyelink(path)
            return recording, bin_to_frames(recording, recording.frame_sync, n_frames)

        readers = {OURS: ours, **({} if args.skip_references else _references(path))}
        load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
        seconds, cpu_seconds, results = _best_times(readers, args.repeats)

        recording, frames = results[OURS]
        print(
            f"file: {path.stat().st_size / 1e6:.1f} MB, {len(recording.samples):,} samples at "
            f"{recording.rate_hz:g} Hz, {len(recording.frame_sync):,} VFRAME messages "
            "(written by study.participants.simulate_participant with study.participants.asc.write_asc)"
        )
        print(
            f"study.ingest: {len(recording.samples):,} samples, {len(recording.frame_sync):,} frame-sync messages "
            f"kept, {int(frames['x_px'].notna().sum()):,} of {len(frames):,} frames with gaze"
        )
        for name, result in results.items():
            if name.startswith("mne"):
                kept = sum("VFRAME" in str(d) for d in result.annotations.description)
                print(f"mne: {result.n_times:,} samples, {kept} VFRAME messages kept (it drops every '!V' message)")
            elif name.startswith("pymovements"):
                print(f"pymovements: {len(result.samples):,} samples")
        print()
        ours_s, ours_cpu = seconds[OURS], cpu_seconds[OURS]
        print(f"best of {args.repeats} {'reader':36s} {'wall s':>7s} {'ratio':>7s} {'CPU s':>7s} {'ratio':>7s}")
        for name, wall in seconds.items():
            print(
                f"{name:46s} {wall:7.3f} {wall / ours_s:6.1f}x {cpu_seconds[name]:7.3f} "
                f"{cpu_seconds[name] / ours_cpu:6.1f}x"
            )
        mne_name = next((name for name in seconds if name.startswith("mne")), None)
        if mne_name is not None:
            ratio, cpu_ratio = seconds[mne_name] / ours_s, cpu_seconds[mne_name] / ours_cpu
            verdict = "met" if ratio >= 20 else "NOT met"
            print(
                f"target (issue 11): study at least 20x faster than MNE -> {ratio:.1f}x wall-clock ({verdict}), "
                f"{cpu_ratio:.1f}x CPU time"
            )
        if load_before is not None:
            load_after = os.getloadavg()
            print(
                f"load average (1 min) before and after the runs: {load_before[0]:.2f}, {load_after[0]:.2f} "
                f"on {os.cpu_count()} cores"
            )


if __name__ == "__main__":
    main()
