"""The official BIDS validator (bids-validator-deno, the test extra), run on an exported dataset."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

VALIDATOR = Path(sys.executable).with_name("bids-validator-deno")
"""The validator beside this environment's Python; the tests that need it are skipped without it."""


def validate(folder: Path, home: Path) -> dict:
    """The validator's JSON report of ``folder`` (every TSV row checked; ``home`` holds its cache)."""
    env = {**os.environ, "HOME": str(home), "DENO_DIR": str(home / "deno"), "NO_COLOR": "1"}
    result = subprocess.run(
        [str(VALIDATOR), "--format", "json", "--max-rows", "-1", str(folder)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert result.stdout, result.stderr
    return json.loads(result.stdout)
