"""Benchmark: read and frame one participant's 10-minute 1000 Hz EyeLink recording.

Times, on the same ~25 MB ASC file:

* ``study.ingest.read_eyelink`` + ``bin_to_frames`` (frame-sync messages kept, 24 fps frames out),
* MNE-Python's ``mne.io.read_raw_eyelink`` (it drops every ``!V`` message, so it cannot frame),
* pymovements' ASC reader (``pymovements.gaze.from_asc``),

and prints seconds and ratios in one run. Target (issue 3): at least 20 times
faster than MNE. Run with ``.venv/bin/python benchmarks/ingest_eyelink.py``
(needs the ``bench`` extra: ``pip install mne pymovements``).

The file comes from the participants simulator's ASC writer
(``study.participants.asc.write_asc``) fed with a synthetic 10-minute gaze
trace (fixations with jitter, saccades, blinks, off-screen looks, one VFRAME
message per 24 fps frame); if that writer is not importable, an equivalent
file is generated here.
"""

from __future__ import annotations

import argparse
import gc
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from study.ingest import bin_to_frames, read_eyelink

DURATION_S = 600.0
RATE_HZ = 1000
FPS = 24.0
START_MS = 2_000_000
LEAD_IN_MS = 1500
VIDEO = "animation_2d.mp4"


def synthetic_trace(duration_s: float = DURATION_S, seed: int = 3) -> dict[str, object]:
    """A 1000 Hz monocular gaze trace with fixations, saccades and blinks (vectorised).

    Returns a dict with ``time_ms``, ``x_px``, ``y_px``, ``pupil``, ``state``
    (0 fixation, 1 saccade, 2 blink, 3 tracking loss), ``events`` (kind,
    start_ms, end_ms, means) and ``frame_ms`` (onset of each 24 fps frame).
    """
    rng = np.random.default_rng(seed)
    n = int(duration_s * RATE_HZ) + LEAD_IN_MS + 500
    time_ms = START_MS + np.arange(n, dtype=np.int64)
    # Fixation durations: gamma, mean 280 ms; saccades 20-60 ms between targets on a 1920 x 1080 screen.
    n_fix = int(n / 200) + 10
    fix_ms = np.maximum(rng.gamma(3.0, 93.0, n_fix).astype(np.int64), 60)
    sac_ms = rng.integers(20, 60, n_fix)
    target = np.column_stack([rng.uniform(-100, 2020, n_fix), rng.uniform(-60, 1140, n_fix)])
    seg_len = fix_ms + sac_ms
    seg_start = np.concatenate([[0], np.cumsum(seg_len)[:-1]])
    keep = seg_start < n
    seg_start, fix_ms, sac_ms, target = seg_start[keep], fix_ms[keep], sac_ms[keep], target[keep]
    seg = np.repeat(np.arange(len(seg_start)), np.diff(np.append(seg_start, n)).clip(0))[:n]
    local = np.arange(n) - seg_start[seg]
    in_sac = local < sac_ms[seg]
    previous = np.vstack([target[:1], target[:-1]])
    p = np.clip((local + 1) / sac_ms[seg], 0, 1)
    x = np.where(in_sac, previous[seg, 0] + (target[seg, 0] - previous[seg, 0]) * p, target[seg, 0])
    y = np.where(in_sac, previous[seg, 1] + (target[seg, 1] - previous[seg, 1]) * p, target[seg, 1])
    x = x + rng.normal(0, 2.0, n)
    y = y + rng.normal(0, 2.0, n)
    pupil = 900 + 50 * np.sin(np.arange(n) / 5000) + rng.normal(0, 5, n)
    state = np.where(in_sac, 1, 0).astype(np.int8)
    # Blinks: about 12 per minute, 80-200 ms, inside fixations.
    n_blinks = int(duration_s / 5)
    blink_start = np.sort(rng.choice(np.arange(2000, n - 500), n_blinks, replace=False))
    blink_len = rng.integers(80, 200, n_blinks)
    blink_end = np.minimum(blink_start + blink_len, n - 1)
    ok = np.append(blink_start[1:] > blink_end[:-1] + 50, True)
    blink_start, blink_end = blink_start[ok], blink_end[ok]
    mark = np.zeros(n + 1, np.int64)
    np.add.at(mark, blink_start, 1)
    np.add.at(mark, blink_end + 1, -1)
    blinking = np.cumsum(mark)[:n] > 0
    x[blinking] = np.nan
    y[blinking] = np.nan
    pupil[blinking] = 0.0
    state[blinking] = 2

    rows = []
    for s, f, sc in zip(seg_start.tolist(), fix_ms.tolist(), sac_ms.tolist()):
        e = min(s + sc + f, n) - 1
        if s + sc - 1 < n:
            rows.append(("saccade", s, min(s + sc - 1, n - 1)))
        if s + sc < n:
            rows.append(("fixation", s + sc, e))
    rows += [("blink", int(a), int(b)) for a, b in zip(blink_start, blink_end)]
    events = pd.DataFrame(rows, columns=["kind", "i0", "i1"])
    events["start_ms"] = START_MS + events["i0"]
    events["end_ms"] = START_MS + events["i1"]
    # Event summaries from the end points are enough for a reading benchmark (blinks: NaN).
    events["x_mean"] = (x[events["i0"]] + x[events["i1"]]) / 2
    events["y_mean"] = (y[events["i0"]] + y[events["i1"]]) / 2
    events["pupil_mean"] = pupil[events["i0"]]
    events["x_start"], events["y_start"] = x[events["i0"]], y[events["i0"]]
    events["x_end"], events["y_end"] = x[events["i1"]], y[events["i1"]]
    events["amplitude_deg"] = np.hypot(events["x_end"] - events["x_start"], events["y_end"] - events["y_start"]) / 40.0
    events["peak_velocity"] = events["amplitude_deg"] * 30.0
    n_frames = int(duration_s * FPS)
    frame_ms = START_MS + LEAD_IN_MS + np.ceil(np.arange(n_frames) * RATE_HZ / FPS - 1e-9).astype(np.int64)
    return {"time_ms": time_ms, "x_px": x, "y_px": y, "pupil": pupil, "state": state,
            "events": events.sort_values("start_ms", kind="stable").reset_index(drop=True),
            "frame_ms": frame_ms, "n_frames": n_frames}


def _write_with_simulator(path: Path, trace: dict[str, object]) -> bool:
    """Write the trace with the participants simulator's ASC writer, if it is there."""
    try:
        from study.participants.asc import write_asc
        from study.participants.simulate_screen import EyeRecording
    except ImportError:
        return False
    try:
        recording = EyeRecording(
            time_ms=trace["time_ms"], x_px=trace["x_px"], y_px=trace["y_px"], pupil=trace["pupil"],
            state=trace["state"], events=trace["events"], frame_ms=trace["frame_ms"],
            calibration_offset_px=(3.0, -2.0), screen_width_px=1920, screen_height_px=1080, video_name=VIDEO,
        )
        write_asc(path, recording, participant_id="P01")
    except TypeError:  # the writer's API changed: fall back to the local writer
        return False
    return True


def _write_locally(path: Path, trace: dict[str, object]) -> None:
    """An EDF2ASC-like file: preamble, START block, samples, events, VFRAME messages, END."""
    time_ms = trace["time_ms"]
    fmt = lambda v: "   ." if not np.isfinite(v) else f"{v:7.1f}"
    status = np.where(trace["state"] == 3, ".C.", "...")
    samples = [f"{t}\t{fmt(x)}\t{fmt(y)}\t{p:7.1f}\t{s}" for t, x, y, p, s in
               zip(time_ms.tolist(), trace["x_px"].tolist(), trace["y_px"].tolist(), trace["pupil"].tolist(), status.tolist())]
    others: list[tuple[int, int, str]] = []
    for e in trace["events"].itertuples(index=False):
        letter = {"fixation": "FIX", "saccade": "SACC", "blink": "BLINK"}[e.kind]
        others.append((e.i0, 0, f"S{letter} L {e.start_ms}"))
        if e.kind == "fixation":
            tail = f"\t{fmt(e.x_mean)}\t{fmt(e.y_mean)}\t{fmt(e.pupil_mean)}"
        elif e.kind == "saccade":
            tail = f"\t{fmt(e.x_start)}\t{fmt(e.y_start)}\t{fmt(e.x_end)}\t{fmt(e.y_end)}\t{fmt(e.amplitude_deg)}\t{fmt(e.peak_velocity)}"
        else:
            tail = ""
        others.append((e.i1 + 1, -1, f"E{letter} L {e.start_ms}\t{e.end_ms}\t{e.end_ms - e.start_ms + 1}{tail}"))
    for number, t in enumerate(trace["frame_ms"].tolist(), start=1):
        others.append((t - START_MS, 1, f"MSG\t{t} !V VFRAME {number} 0 0 {VIDEO}"))
    others.sort()
    lines = ["** DATE: Mon Jan  1 09:00:00 2024", "** TYPE: EDF_FILE BINARY EVENT SAMPLE TAGGED", "**", "",
             f"START\t{START_MS} \tLEFT\tSAMPLES\tEVENTS", "PRESCALER\t1", "VPRESCALER\t1", "PUPIL\tAREA",
             "EVENTS\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2",
             "SAMPLES\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2"]
    j = 0
    for i, line in enumerate(samples):
        while j < len(others) and others[j][0] <= i:
            lines.append(others[j][2])
            j += 1
        lines.append(line)
    lines += [o[2] for o in others[j:]]
    lines.append(f"END\t{int(time_ms[-1]) + 1} \tSAMPLES\tEVENTS\tRES\t  38.00\t  38.00")
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="best of this many runs per reader (runs interleaved)")
    parser.add_argument("--duration-s", type=float, default=DURATION_S)
    parser.add_argument("--skip-references", action="store_true", help="time study.ingest only")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "P01.asc"
        trace = synthetic_trace(args.duration_s)
        source = "study.participants.asc.write_asc" if _write_with_simulator(path, trace) else "the benchmark's own writer"
        n_frames = int(trace["n_frames"])
        print(f"file: {path.stat().st_size / 1e6:.1f} MB, {len(trace['time_ms']):,} samples at {RATE_HZ} Hz, "
              f"{n_frames:,} VFRAME messages (written by {source})")

        def ours():
            recording = read_eyelink(path)
            return recording, bin_to_frames(recording, recording.frame_sync, n_frames)

        readers = {"study.ingest read_eyelink + bin_to_frames": ours}
        if not args.skip_references:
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

        # Interleaved repeats, best of each, so that a busy machine slows every reader alike; CPU seconds
        # (this process only) as well as wall-clock seconds, since a shared machine inflates the latter.
        seconds = {name: float("inf") for name in readers}
        cpu_seconds = {name: float("inf") for name in readers}
        results = {}
        for _ in range(args.repeats):
            for name, function in readers.items():
                results.pop(name, None)  # each run starts without its previous result in memory
                gc.collect()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    start, start_cpu = time.perf_counter(), time.process_time()
                    results[name] = function()
                    seconds[name] = min(seconds[name], time.perf_counter() - start)
                    cpu_seconds[name] = min(cpu_seconds[name], time.process_time() - start_cpu)

        recording, frames = results["study.ingest read_eyelink + bin_to_frames"]
        start = time.perf_counter()
        read_eyelink(path)
        read_only = time.perf_counter() - start
        ours_s = seconds["study.ingest read_eyelink + bin_to_frames"]
        print(f"study.ingest: {len(recording.samples):,} samples, {len(recording.frame_sync):,} frame-sync messages kept, "
              f"{int(frames['x_px'].notna().sum()):,} of {len(frames):,} frames with gaze (read alone: {read_only:.3f} s)")
        for name, result in results.items():
            if name.startswith("mne"):
                kept = sum("VFRAME" in str(d) for d in result.annotations.description)
                print(f"mne: {result.n_times:,} samples, {kept} VFRAME messages kept (it drops every '!V' message)")
            elif name.startswith("pymovements"):
                print(f"pymovements: {len(result.samples):,} samples")
        print()
        ours_cpu = cpu_seconds["study.ingest read_eyelink + bin_to_frames"]
        print(f"{'reader':44s} {'wall s':>7s} {'ratio':>7s} {'CPU s':>7s} {'ratio':>7s}")
        for name, wall in seconds.items():
            print(f"{name:44s} {wall:7.3f} {wall / ours_s:6.1f}x {cpu_seconds[name]:7.3f} "
                  f"{cpu_seconds[name] / ours_cpu:6.1f}x")
        mne = next((k for k in seconds if k.startswith("mne")), None)
        if mne is not None:
            ratio, cpu_ratio = seconds[mne] / ours_s, cpu_seconds[mne] / ours_cpu
            verdict = "met" if ratio >= 20 else "NOT met"
            print(f"target (issue 3): at least 20x faster than MNE -> {ratio:.1f}x wall-clock ({verdict}), {cpu_ratio:.1f}x CPU time")
        if hasattr(os, "getloadavg"):
            print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
