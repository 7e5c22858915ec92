"""Kill under load, as a slow test: benchmarks/survey_durability.py on SQLite and PostgreSQL must count no loss."""

from __future__ import annotations

import subprocess
import sys

import pytest

from _survey_data import ROOT

pytestmark = pytest.mark.slow


def test_fifty_respondents_survive_a_sigkill_on_sqlite_and_postgresql():
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "survey_durability.py"), "--respondents", "50"],
        capture_output=True,
        text=True,
        timeout=540,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    header, *rows = [line.split() for line in done.stdout.splitlines()[:3]]
    table = {row[0]: dict(zip(header, row, strict=True)) for row in rows}
    assert set(table) == {"sqlite", "postgresql"}
    for database, row in table.items():
        assert row["finished"] == row["complete"] == "50", database
        assert row["acknowledged"] == row["stored"] and int(row["acknowledged"]) >= 196, database
        assert (row["lost"], row["duplicates"], row["partial"], row["5xx"]) == ("0", "0", "0", "0"), database
        assert 0 < int(row["at_kill"]) < int(row["acknowledged"]), database  # killed mid-run
