"""A small study of RECORDED participants, for the tests that need real-looking device files.

It lives in tests/ itself (on the path of every test folder: tests/conftest.py is there), as both
the participants tests and the export command tests use it.

:func:`write_recorded_study` simulates two participants per experiment through a
throw-away protocol (the participants stage writes their ASC and headset files),
copies the files into ``recordings/`` under lab-style names, and writes a
protocol that lists them as ``source: recorded`` with their metadata. The
second screen participant's validation is rewritten POOR (average 2.31 deg,
worst point 3.12 deg), so that declared exclusions have someone to exclude.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from study.protocol import load_protocol
from study.runner import run_protocol, stage_dir

SCHEDULES = {"screen": "{scenarios_by_people: {2: 2, 3: 2}}", "vr": "{permutations: 1}"}
"""Tiny schedules: 4 screen scenarios (20 s), 6 VR situations (30 s)."""

PEOPLE = {
    "screen": [("anna", "f", 27.0, "P01"), ("ben", "m", 31.0, "P02")],
    "vr": [("carl", "m", 24.0, "P01"), ("dora", "f", 23.0, "P02")],
}
"""Per experiment: (id, sex, age, the simulated participant whose file it is)."""

POOR_VALIDATION = "!CAL VALIDATION HV9 L LEFT  POOR ERROR 2.31 avg. 3.12 max  OFFSET 2.05 deg. 60.2,-51.0 pix."
"""The validation line ``ben``'s file carries instead of the simulator's GOOD one."""

DRIFT_CORRECTIONS = (
    "DRIFTCORRECT L LEFT  at 960,540  OFFSET 0.20 deg.  7.0,3.5 pix.",
    "DRIFTCORRECT L LEFT  at 960,540  OFFSET 0.40 deg.  14.0,-6.0 pix.",
)
"""Two drift checks written into ``anna``'s file before its recording block (mean 0.3 deg, max 0.4)."""

NO_CLIP = "    stimuli: {render: false, voices: false}\n"
"""The areas of interest without rendering the clip or its voices (what these tests need, in seconds)."""

_SIMULATE = """\
name: simulated
seed: 3
paths: {{runs: runs}}
models: {{folds: 2}}
experiments:
{experiments}
"""

_RECORDED = """\
name: {name}
seed: 3
paths: {{runs: runs}}
models: {{folds: 2}}
experiments:
{experiments}
"""


def _with_poor_validation(text: str) -> str:
    return re.sub(r"!CAL VALIDATION HV9 L LEFT .*", POOR_VALIDATION, text, count=1)


def _with_drift_corrections(text: str) -> str:
    start = re.search(r"^START\t(\d+)", text, flags=re.MULTILINE)
    t = int(start[1])
    lines = "".join(f"MSG\t{t - 40 + 10 * k} {d}\n" for k, d in enumerate(DRIFT_CORRECTIONS))
    return text[: start.start()] + lines + text[start.start() :]


def write_recorded_study(
    root: Path,
    *,
    experiments: tuple[str, ...] = ("screen", "vr"),
    exclude: dict[str, str] | None = None,
    ingest: dict[str, str] | None = None,
    name: str = "recorded",
) -> Path:
    """Write ``root/recordings/`` and ``root/<name>.yaml`` (recorded participants); return the protocol path.

    Parameters
    ----------
    experiments : tuple of str
    exclude : dict, optional
        Per experiment, the YAML flow mapping of its ``ingest.exclude`` (e.g.
        ``{"screen": "{validation: POOR}"}``).
    ingest : dict, optional
        Per experiment, further ``ingest`` keys as YAML lines' text (e.g. ``"aois: aois.csv"``).
    """
    root.mkdir(parents=True, exist_ok=True)
    recordings = root / "recordings"
    if not recordings.is_dir():
        blocks = "".join(
            f"  {e}:\n    schedule: {SCHEDULES[e]}\n{NO_CLIP}    participants: {{count: 2}}\n    window_sizes: [12]\n"
            for e in ("screen", "vr")
        )
        simulated = root / "simulated.yaml"
        simulated.write_text(_SIMULATE.format(experiments=blocks))
        protocol = load_protocol(simulated)
        run_protocol(protocol, until="participants")
        raw = stage_dir(protocol, "participants")
        recordings.mkdir()
        for experiment, people in PEOPLE.items():
            suffix = ".asc" if experiment == "screen" else ".csv"
            for person, _, _, source in people:
                shutil.copyfile(raw / experiment / "raw" / f"{source}{suffix}", recordings / f"{person}{suffix}")
        ben = recordings / "ben.asc"
        ben.write_text(_with_poor_validation(ben.read_text()))
        anna = recordings / "anna.asc"
        anna.write_text(_with_drift_corrections(anna.read_text()))
    blocks = []
    for experiment in experiments:
        suffix = ".asc" if experiment == "screen" else ".csv"
        files = "".join(
            f"        - {{id: {person}, path: recordings/{person}{suffix}, sex: {sex}, age_y: {age}}}\n"
            for person, sex, age, _ in PEOPLE[experiment]
        )
        extra = ""
        if exclude and experiment in exclude:
            extra += f"      exclude: {exclude[experiment]}\n"
        if ingest and experiment in ingest:
            extra += f"      {ingest[experiment]}\n"
        blocks.append(
            f"  {experiment}:\n    schedule: {SCHEDULES[experiment]}\n{NO_CLIP}"
            f"    participants:\n      source: recorded\n      files:\n{files}"
            + (f"    ingest:\n{extra}" if extra else "")
            + "    window_sizes: [12]\n"
        )
    path = root / f"{name}.yaml"
    path.write_text(_RECORDED.format(name=name, experiments="".join(blocks)))
    return path
