"""``study robot perceive``: a recorded session's bodies (and array audio) -> a person-track file, offline.

For checking perception after the fact, before a study: the track file is what ``study robot
live --tracks`` reads, and the evidence file (``--evidence``) says per person and frame what was
detected and from what (docs/perception.md, "Checking perception on a recorded session").
"""

from __future__ import annotations

import os
import tempfile
from collections import Counter
from pathlib import Path

from study.errors import DataError
from study.perception.bodies import BodySource
from study.perception.chain import PerceivedFrame, perceive_session
from study.perception.joints import JOINT_SETS
from study.perception.sound import MIC_ARRAYS, read_wav
from study.protocol import load_protocol
from study.robot.tracks import parse_line


def _write_atomically(path: Path, lines: list[str]) -> None:
    """Write ``lines`` to ``path`` through a temporary file beside it: a failure leaves nothing half-written."""
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise DataError(f"{path}: the folder {folder} does not exist")
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".partial")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.writelines(line + "\n" for line in lines)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def perceive(
    protocol_path: Path,
    bodies: str,
    out: Path,
    audio: Path | None = None,
    layout: str = "screen",
    evidence: Path | None = None,
) -> str:
    """Perceive a recorded session with the protocol's ``robot.perception.sensors``; write its person tracks.

    Parameters
    ----------
    protocol_path : Path
        The protocol: its ``robot.perception.sensors`` (sensor, calibration, thresholds) and the predictor's
        rate (``robot.perception.rate_hz``), as ``study robot live --perception`` reads them.
    bodies : str
        The bodies stream: a JSON-lines file or ``-``.
    out : Path
        The person-track file written (one JSON line per frame at the predictor's rate).
    audio : Path, optional
        The microphone array's WAV file, time 0 at the bodies stream's time 0.
    layout : {"screen", "vr"}
        Whose predictor's rate the frames are at.
    evidence : Path, optional
        Also write each frame's percepts with their evidence there.

    Returns
    -------
    str
        One summary line.
    """
    protocol = load_protocol(protocol_path)
    config = protocol.robot.perception.sensors
    rate_hz = getattr(protocol.robot.perception.rate_hz, layout)
    recording = read_wav(audio, MIC_ARRAYS[config.sound.array]) if audio is not None else None
    with BodySource(bodies, JOINT_SETS[config.sensor]) as source:
        frames = list(source)
    if not frames:
        raise DataError(f"{bodies}: no frames in the bodies stream")
    perceived = perceive_session(frames, config, rate_hz, recording)
    lines = [frame.track_line() for frame in perceived]
    for number, line in enumerate(lines, start=1):
        parse_line(line, str(out), number)  # every line is a record of the person-track stream
    _write_atomically(out, lines)
    if evidence is not None:
        _write_atomically(evidence, [frame.evidence_line() for frame in perceived])
    return _summary(perceived, out, rate_hz)


def _summary(perceived: list[PerceivedFrame], out: Path, rate_hz: float) -> str:
    counts: Counter[str] = Counter()
    ids: set[str] = set()
    for frame in perceived:
        for percept in frame.percepts:
            ids.add(percept.id)
            for name in ("talking", "waving", "pointing", "arms_crossed", "entering", "leaving"):
                counts[name] += bool(getattr(percept, name))
    found = ", ".join(f"{name} {counts[name]}" for name in counts if counts[name]) or "no actions"
    return (
        f"{len(perceived)} frames at {rate_hz:g} fps, {len(ids)} body ids, person-frames with {found}: "
        f"tracks written to {out}"
    )


__all__ = ["perceive"]
