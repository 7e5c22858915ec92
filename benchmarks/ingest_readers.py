"""Benchmark: every screen reader's speed, on its largest example file and on one 10-minute participant.

Times each reader of issue 28 (``study.ingest.tobii``, ``iohub``, ``pupil``, ``smi``, ``neon``, ``eyegaze``)

* on its largest example file in ``tests/ingest/fixtures/`` (small: they show fixed costs), and
* on one simulated participant's 10-minute, 1000 Hz recording (600,000 samples, 14,400 VFRAME messages)
  written in each format by the test suite's writers (``tests/_tracker_files.py``), read and framed
  into 24 fps frames,

against the reference of the same recording as EyeLink ASC (``study.ingest.read_eyelink`` + framing),
and prints the best of ``--runs`` runs in wall-clock seconds, samples per second and the ratio to the
ASC reader. The eye-tracked headset log is timed apart (read, world gaze, resampled onto 0.04 s steps),
on a 10-minute log at 90 Hz. Run with ``.venv/bin/python benchmarks/ingest_readers.py``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the format writers the tests use (tests/_tracker_files.py)

import _tracker_files as writers  # noqa: E402

from study import ingest  # noqa: E402
from study.ingest.build import Eye, TrackerSamples, messages_table, tracker_recording  # noqa: E402
from study.ingest.eyegaze import read_eye_headset, resample_eye_gaze  # noqa: E402
from study.ingest.formats import recording_files  # noqa: E402

FIXTURES = ROOT / "tests" / "ingest" / "fixtures"
EXAMPLES = {
    "tobii_pro_lab": FIXTURES / "tobii" / "pro_lab_manual.tsv",
    "titta": FIXTURES / "tobii" / "titta_manual.tsv",
    "titta_hdf5": FIXTURES / "tobii" / "titta_manual.h5",
    "pupil_core": FIXTURES / "pupil" / "000" / "gaze_positions.csv",
    "begaze": FIXTURES / "smi" / "begaze_pymovements.txt",
    "neon": FIXTURES / "neon" / "demo_recording" / "info.json",
    "eyelink": FIXTURES / "eyelink" / "eyelink_binocular_example.asc",
}


def _best(fn: Callable[[], object], runs: int) -> float:
    best = np.inf
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return float(best)


def _recording(minutes: float) -> ingest.EyeLinkRecording:
    """A 1000 Hz recording: a slow gaze sweep with 2% lost samples and a VFRAME message every 1000/24 ms."""
    rng = np.random.default_rng(28)
    n = int(minutes * 60_000)
    t = 1_000_000.0 + np.arange(n)
    x = 960 + 600 * np.sin(np.arange(n) / 3000) + rng.normal(0, 2, n)
    y = 540 + 300 * np.cos(np.arange(n) / 4100) + rng.normal(0, 2, n)
    lost = rng.random(n) < 0.02
    x[lost] = y[lost] = np.nan
    frames = np.arange(int(minutes * 60 * 24))
    onsets = np.round(t[0] + 500 + frames * 1000 / 24)
    texts = [f"!V VFRAME {k + 1} 0 0 clip.mp4" for k in frames]
    read = TrackerSamples(
        t, {"left": Eye(x, y, np.full(n, 800.0))}, np.arange(n) + 2, messages_table(onsets, texts, frames)
    )
    return tracker_recording(Path("synthetic"), read)


def _write_asc(rec: ingest.EyeLinkRecording, path: Path) -> Path:
    g = rec.gaze()
    lines = [
        "** CONVERTED FROM synthetic.edf",
        f"START\t{int(g['time_ms'].iloc[0])} \tLEFT\tSAMPLES\tEVENTS",
        "SAMPLES\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2",
    ]
    msgs = iter(zip(rec.messages["time_ms"].astype(int), rec.messages["text"], strict=True))
    pending = next(msgs, None)
    for tm, xv, yv in zip(g["time_ms"].astype(int), g["x_px"], g["y_px"], strict=True):
        while pending is not None and pending[0] <= tm:
            lines.append(f"MSG\t{pending[0]} {pending[1]}")
            pending = next(msgs, None)
        lines.append(f"{tm}\t{xv:.1f}\t{yv:.1f}\t800.0\t..." if np.isfinite(xv) else f"{tm}\t   .\t   .\t0.0\t...")
    lines.append(f"END\t{int(g['time_ms'].iloc[-1])} \tSAMPLES\tEVENTS\tRES\t38.00\t38.00")
    path.write_text("\n".join(lines) + "\n")
    return path


def _size(path: Path) -> int:
    """The bytes a recording's reader reads (a Pupil export's or a Neon recording's whole folder)."""
    _, files = recording_files(path)
    return sum(f.stat().st_size for f in files)


def _shown(path: Path) -> str:
    """The file's name, with its folder's for a recording that is a folder (``demo_recording/info.json``)."""
    return f"{path.parent.name}/{path.name}" if path.name in ("info.json", "gaze_positions.csv") else path.name


def _frame(path: Path, n_frames: int) -> Callable[[], object]:
    def run() -> object:
        rec = ingest.read_screen_recording(path)
        sync = rec.frame_sync if len(rec.frame_sync) else ingest.clip_start_sync(rec.messages, n_frames, 24.0)
        return ingest.bin_to_frames(rec, sync, n_frames, fps=24.0)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    rows = []
    for fmt, path in EXAMPLES.items():
        seconds = _best(lambda p=path: ingest.read_screen_recording(p), args.runs)
        n = len(ingest.read_screen_recording(path).samples)
        rows.append((f"{fmt} example", _shown(path), f"{_size(path) / 1e3:.1f} kB", n, seconds))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rec = _recording(args.minutes)
        n_frames = int(args.minutes * 60 * 24) - 24
        files = {
            "eyelink (reference)": _write_asc(rec, folder / "p.asc"),
            "tobii_pro_lab": writers.write_tobii_pro_lab(rec, folder / "p_prolab.tsv"),
            "titta": writers.write_titta(rec, folder / "p_titta.tsv"),
            "iohub": writers.write_iohub_file(rec, folder / "p.hdf5"),
            "pupil_core": writers.write_pupil_export(rec, folder / "pupil" / "000"),
            "begaze": writers.write_begaze(rec, folder / "p_begaze.txt"),
            "neon": writers.write_neon(rec, folder / "neon"),
        }
        for fmt, path in files.items():
            run = _frame(path, n_frames)
            run()  # (warm: imports)
            rows.append(
                (
                    f"{fmt} {args.minutes:g} min",
                    _shown(path),
                    f"{_size(path) / 1e6:.1f} MB",
                    len(rec.samples),
                    _best(run, args.runs),
                )
            )
        head = pd.DataFrame({"time_s": np.arange(int(args.minutes * 60 * 90)) / 90.0})
        head = head.assign(yaw_deg=30 * np.sin(head["time_s"] / 5), pitch_deg=5.0, roll_deg=0.0)
        log = writers.write_eye_headset(head, folder / "eyes.csv")
        steps = int(args.minutes * 60 * 25) - 25

        def eyes() -> object:
            samples = read_eye_headset(log)
            return resample_eye_gaze(samples, steps, step_s=0.04, start_s=0.0, max_gap_s=0.25, source=log)

        rows.append(
            (
                f"headset_eye {args.minutes:g} min",
                log.name,
                f"{log.stat().st_size / 1e6:.1f} MB",
                len(head),
                _best(eyes, args.runs),
            )
        )
    reference = next(r[4] for r in rows if r[0].startswith("eyelink (reference)"))
    print(f"{'reader / file':<28} {'file':<34} {'size':>9} {'samples':>9} {'wall s':>8} {'samples/s':>11} {'/ ASC':>6}")
    for name, file, size, n, seconds in rows:
        ratio = f"{seconds / reference:.2f}" if "min" in name and "headset" not in name else ""
        print(f"{name:<28} {file:<34} {size:>9} {n:>9,} {seconds:>8.3f} {n / seconds:>11,.0f} {ratio:>6}")
    print("ratio: the reader's read-and-frame time over the EyeLink ASC reader's on the same recording")


if __name__ == "__main__":
    main()
