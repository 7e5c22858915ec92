"""CPU time of collecting the default suite, with and without bytecode written (issue 24).

Every pytest process (each xdist worker too) collects the whole suite. Where
``PYTHONDONTWRITEBYTECODE`` is set, as on the project's shared machines, it
compiles ``study/`` from source and rewrites every test module's asserts again
each time; the issue put that at about 20 s a worker. ``make test`` therefore
lets bytecode be written (see the Makefile). This script copies the tracked
files into a temporary folder, so no ``__pycache__`` is there, and collects
the suite there three times (``pytest --collect-only -q -n 0``): with
``PYTHONDONTWRITEBYTECODE=1`` (each run alike), then without it, cold (the
run that writes the cache) and warm (every later run). It prints each run's
CPU seconds (user + system) and wall seconds, and the CPU against the first
and against the issue's 20 s, as ratios.

Run: ``.venv/bin/python benchmarks/suite_collection.py``
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ISSUE_REFERENCE_S = 20.0
"""Collection per xdist worker as issue 24 measured it (with PYTHONDONTWRITEBYTECODE set)."""


def _copy_tracked(target: Path) -> None:
    """The files git tracks, into ``target`` (no caches, no runs)."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True, capture_output=True).stdout
    for name in listed.decode().split("\0"):
        if name and (REPO / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            (target / name).write_bytes((REPO / name).read_bytes())


def _collect(folder: Path, write_bytecode: bool) -> tuple[float, float, str]:
    """CPU and wall seconds of one collection in ``folder``, and pytest's summary line."""
    env = {**os.environ, "PYTHONPATH": str(folder)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if not write_bytecode:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-n", "0", "-p", "no:cacheprovider"],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        raise SystemExit(f"collection failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    return cpu, wall, lines[-1]


def main() -> int:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        _copy_tracked(folder)
        runs = [
            ("PYTHONDONTWRITEBYTECODE=1", False),
            ("bytecode written, cold", True),
            ("bytecode written, warm", True),
        ]
        print(f"{'collection':<27} {'CPU s':>6} {'wall s':>7} {'/ first':>8} {'/ issue 20 s':>13}  pytest")
        first = None
        for label, write in runs:
            cpu, wall, summary = _collect(folder, write)
            first = first or cpu
            print(
                f"{label:<27} {cpu:>6.1f} {wall:>7.1f} {cpu / first:>8.2f} {cpu / ISSUE_REFERENCE_S:>13.2f}  {summary}"
            )
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (wall times grow with it, CPU times less)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
