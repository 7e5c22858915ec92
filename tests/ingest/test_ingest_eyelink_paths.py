"""The EyeLink reader's fast paths against its general paths, sample by sample, on generated files.

The fast readers (fixed-width sample decoding, bulk MSG, VFRAME and event lines) promise the result
the general ones (pandas' C reader, regular expressions, ``str.split``) give, or the same error. Every
file here is read both ways (``_read_eyelink(..., fast=False)`` takes the general readers only) and
every table is compared value by value, floats bit for bit (so -0.0 is not 0.0).
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from study.errors import DataError
from study.ingest.eyelink import _messages, _read_eyelink, read_eyelink, reader
from study.ingest.recording import EyeLinkRecording

from _ingest_asc import FIXTURES
from _ingest_generated_asc import EYES, RATES, BlockSpec, every_layout, generate_asc, random_asc

TABLES = (
    "samples",
    "messages",
    "events",
    "blocks",
    "frame_sync",
    "inputs",
    "calibrations",
    "validation_points",
    "drift_corrections",
)


def _assert_same_column(name: str, column: str, fast: pd.Series, general: pd.Series) -> None:
    where = f"{name}.{column}"
    assert fast.dtype == general.dtype, where
    a, b = fast.to_numpy(), general.to_numpy()
    if a.dtype.kind == "f":
        nan = np.isnan(a)
        assert (nan == np.isnan(b)).all(), f"{where}: missing at rows {np.flatnonzero(nan != np.isnan(b))[:5]}"
        a, b = a[~nan], b[~nan]
        differ = np.flatnonzero(a.view(np.int64) != b.view(np.int64))
        assert len(differ) == 0, f"{where}: {a[differ[:3]].tolist()} against {b[differ[:3]].tolist()}"
    else:
        assert a.tolist() == b.tolist(), where


def assert_same_recording(fast: EyeLinkRecording, general: EyeLinkRecording) -> None:
    for name in TABLES:
        a, b = getattr(fast, name), getattr(general, name)
        assert list(a.columns) == list(b.columns), name
        assert len(a) == len(b), name
        for column in a.columns:
            _assert_same_column(name, column, a[column], b[column])
        pd.testing.assert_frame_equal(a, b, check_exact=True)  # (index and categories as well)
    assert dict(fast.header) == dict(general.header)


def read_both(path, **kwargs) -> tuple[object, object]:
    """Each path's recording, or its error message."""
    outcomes = []
    for fast in (True, False):
        try:
            outcomes.append(_read_eyelink(path, fast=fast, **kwargs))
        except DataError as error:
            outcomes.append(f"DataError: {error}")
    return outcomes[0], outcomes[1]


def assert_same_outcome(path, **kwargs) -> object:
    fast, general = read_both(path, **kwargs)
    if isinstance(fast, str) or isinstance(general, str):
        assert fast == general
    else:
        assert_same_recording(fast, general)
    return fast


class _Spy:
    """Counts the lines handed to a general reader while the fast path runs."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.sample_lines = 0
        self.message_lines = 0
        self.frame_messages = 0
        read_csv, msg_line, frame_sync = pd.read_csv, _messages.MSG_LINE, _messages.frame_sync_from_messages
        spy = self

        def counting_read_csv(data, *args, **kwargs):
            spy.sample_lines += data.getvalue().count(b"\n")
            return read_csv(data, *args, **kwargs)

        class CountingPattern:
            def fullmatch(self, text):
                spy.message_lines += 1
                return msg_line.fullmatch(text)

        def counting_frame_sync(messages, *args, **kwargs):
            spy.frame_messages += len(messages)
            return frame_sync(messages, *args, **kwargs)

        monkeypatch.setattr(pd, "read_csv", counting_read_csv)
        monkeypatch.setattr(_messages, "MSG_LINE", CountingPattern())
        monkeypatch.setattr(_messages, "frame_sync_from_messages", counting_frame_sync)


def _write(tmp_path, data: bytes, name: str = "p01.asc"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


# -- every layout, eye and rate ---------------------------------------------------------------------------


@pytest.mark.parametrize("rate_hz", RATES)
@pytest.mark.parametrize("eyes", EYES)
def test_every_sample_layout_reads_the_same_both_ways(tmp_path, monkeypatch, eyes, rate_hz):
    # One block per combination of status, velocity, resolution and input columns, edf2asc's formats.
    data = generate_asc(np.random.default_rng(rate_hz + len(eyes)), every_layout(eyes, rate_hz))
    path = _write(tmp_path, data)
    general = _read_eyelink(path, fast=False)
    spy = _Spy(monkeypatch)
    fast = _read_eyelink(path)
    assert_same_recording(fast, general)
    # The layouts are all there, and the fast readers took nearly all lines of edf2asc's formats.
    blocks = fast.blocks
    assert len(blocks) == 16 and set(blocks["eyes"]) == {eyes} and set(blocks["rate_hz"]) == {float(rate_hz)}
    assert blocks[["has_status", "velocity", "resolution", "input"]].drop_duplicates().shape[0] == 16
    assert len(fast.samples) == 16 * 40 and len(fast.frame_sync) > 0 and len(fast.events) > 0
    assert spy.sample_lines < 0.1 * len(fast.samples)
    assert spy.message_lines < 0.5 * len(fast.messages)
    assert spy.frame_messages < 0.5 * len(fast.messages)


def test_every_sample_type_and_number_format_reads_the_same_both_ways(tmp_path):
    blocks = [
        BlockSpec(eyes=eyes, sample_type=kind, width=width, decimals=decimals, missing_pad=pad, n_samples=30)
        for eyes in EYES
        for kind in ("GAZE", "HREF", "PUPIL")
        for width, decimals, pad in ((7, 1, 3), (8, 2, 4), (6, 0, 0), (9, 3, 6))
    ]
    path = _write(tmp_path, generate_asc(np.random.default_rng(1), blocks))
    recording = assert_same_outcome(path)
    assert set(recording.blocks["sample_type"]) == {"GAZE", "HREF", "PUPIL"}
    assert "x_left" in recording.samples and "x_px" in recording.samples  # HREF columns carry no unit


@pytest.mark.parametrize("rate_hz", RATES)
@pytest.mark.parametrize("eyes", EYES)
def test_remote_mode_layouts_read_the_same_both_ways(tmp_path, monkeypatch, eyes, rate_hz):
    # Remote-mode blocks (HTARGET) of every layout, and at 2000 Hz also in whole milliseconds.
    specs = [replace(spec, remote=True) for spec in every_layout(eyes, rate_hz)[::2]]
    if rate_hz == 2000:
        specs += [replace(spec, whole_ms=True) for spec in specs[:4]]
    path = _write(tmp_path, generate_asc(np.random.default_rng(7 * rate_hz + len(eyes)), specs))
    general = _read_eyelink(path, fast=False)
    spy = _Spy(monkeypatch)
    fast = _read_eyelink(path)
    assert_same_recording(fast, general)
    assert set(fast.blocks["mode"]) == {"remote"} and fast.samples["target_flags"].str.len().eq(13).all()
    # The word decoder took most lines (a line is read in two parts, and either may have an odd layout).
    assert spy.sample_lines < 0.2 * len(fast.samples)
    assert len(fast.samples) == len(specs) * 40


@pytest.mark.parametrize("seed", range(30))
def test_random_files_read_the_same_both_ways(tmp_path, seed):
    path = _write(tmp_path, random_asc(seed))
    recording = assert_same_outcome(path)
    assert not isinstance(recording, str), recording  # the generated files are all readable
    assert len(recording.blocks) >= 1


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("bulk_from", [0, 10**9])
def test_the_readers_chosen_by_size_read_as_the_general_ones(tmp_path, monkeypatch, seed, bulk_from):
    # read_eyelink takes the bulk readers of MSG and event lines from a number of them on, the general
    # readers below (a small file's fixed cost): with every choice the recording is the general readers'.
    monkeypatch.setattr(reader, "_BULK_MESSAGES_FROM", bulk_from)
    monkeypatch.setattr(reader, "_BULK_EVENTS_FROM", bulk_from if seed % 2 else 10**9 - bulk_from)
    path = _write(tmp_path, random_asc(300 + seed))
    assert_same_recording(read_eyelink(path), _read_eyelink(path, fast=False))


@pytest.mark.parametrize("seed", range(4))
def test_custom_frame_pattern_and_encoding_read_the_same_both_ways(tmp_path, seed):
    path = _write(tmp_path, random_asc(100 + seed))
    assert_same_outcome(path, frame_pattern=r"VFRAME\s+(?P<frame>\d+)(?:\s+(?P<x>\S+))?")
    assert_same_outcome(path, encoding="latin-1")


@pytest.mark.parametrize("seed", range(12))
def test_truncated_files_read_the_same_both_ways(tmp_path, seed):
    data = random_asc(200 + seed)
    rng = np.random.default_rng(seed)
    cut = int(rng.integers(len(data) // 3, len(data)))
    path = _write(tmp_path, data[:cut])
    assert_same_outcome(path)
    assert_same_outcome(path, allow_truncated=True)


# -- a malformed line: the same error (or the same result) both ways ----------------------------------------

_STRAY = list("x.-+ \t0e9,\r") + ["\u00e4", "\x00"]


def _corrupt(data: bytes, rng: np.random.Generator) -> bytes:
    lines = data.split(b"\n")
    # Mostly the lines the fast readers take: samples, MSG lines, event end lines.
    fast_kinds = (b"MSG", b"EFI", b"ESA", b"EBL")
    candidates = [i for i, line in enumerate(lines) if line[:1].isdigit() or line[:3] in fast_kinds]
    i = int(rng.choice(candidates)) if candidates and rng.random() < 0.9 else int(rng.integers(0, len(lines)))
    line = lines[i].decode("utf-8", "replace")
    what = int(rng.integers(0, 7))
    at = int(rng.integers(0, len(line) + 1))
    stray = str(rng.choice(_STRAY))
    if what == 0 and line:
        line = line[: min(at, len(line) - 1)] + stray + line[min(at, len(line) - 1) + 1 :]
    elif what == 1:
        line = line[:at] + stray + line[at:]
    elif what == 2:
        line = line[:at] + line[at + 1 :]
    elif what == 3:
        lines.insert(i, lines[i])  # a repeated line
    elif what == 4 and i + 1 < len(lines):
        lines[i], lines[i + 1] = lines[i + 1], lines[i]
    elif what == 5:
        line = line.replace("\t", " ", 1) if rng.random() < 0.5 else line.replace(" ", "", 1)
    elif "\t" in line:  # a tab (a column's edge) that is no longer one
        tabs = [k for k, char in enumerate(line) if char == "\t"]
        k = tabs[int(rng.integers(0, len(tabs)))]
        line = line[:k] + stray.replace("\t", "9") + line[k + 1 :]
    lines[i] = line.encode("utf-8")
    return b"\n".join(lines)


@pytest.mark.parametrize("seed", range(100))
def test_a_corrupted_line_gives_the_same_error_or_result_both_ways(tmp_path, seed):
    rng = np.random.default_rng(1000 + seed)
    blocks = [
        BlockSpec(
            eyes=str(rng.choice(EYES)),
            rate_hz=int(rng.choice(RATES)),
            velocity=bool(rng.random() < 0.3),
            status=bool(rng.random() < 0.8),
            n_samples=int(rng.integers(5, 80)),
            message_share=0.3,
            event_share=0.2,
            width=int(rng.choice([7, 8, 9])),
            decimals=int(rng.choice([1, 2])),
            remote=bool(rng.random() < 0.2),
            whole_ms=bool(rng.random() < 0.5),
        )
        for _ in range(int(rng.integers(1, 3)))
    ]
    data = generate_asc(rng, blocks)
    for _ in range(int(rng.integers(1, 3))):
        data = _corrupt(data, rng)
    assert_same_outcome(_write(tmp_path, data))


def test_the_corruptions_do_reach_the_error_paths(tmp_path):
    # (So that the test above compares errors, not only recordings.)
    errors = 0
    for seed in range(30):
        rng = np.random.default_rng(1000 + seed)
        data = generate_asc(rng, [BlockSpec(n_samples=30, message_share=0.3, event_share=0.2)])
        fast, _ = read_both(_write(tmp_path, _corrupt(data, rng), f"c{seed}.asc"))
        errors += isinstance(fast, str)
    assert 5 <= errors <= 25


# -- real and simulated files -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(p.name for p in FIXTURES.glob("*.asc")))
def test_fixtures_read_the_same_both_ways(name):
    assert_same_outcome(FIXTURES / name, allow_truncated=True)


def test_a_simulated_participant_reads_the_same_both_ways(tmp_path, monkeypatch):
    from study.participants import ScreenParticipantsConfig, simulate_eye_recording, simulate_looks, target_tracks
    from study.participants.asc import write_asc
    from study.schedule import ScreenScheduleConfig, build_schedule

    schedule = build_schedule("screen", ScreenScheduleConfig(scenarios_by_people={2: 1, 3: 1}), 5)
    tracks = target_tracks(schedule)
    config = ScreenParticipantsConfig().simulation
    rng = np.random.default_rng(5)
    looks = simulate_looks(schedule, tracks, config.attention, rng)
    path = tmp_path / "P01.asc"
    write_asc(path, simulate_eye_recording(looks, tracks, schedule.rate_hz, config, rng))
    general = _read_eyelink(path, fast=False)
    spy = _Spy(monkeypatch)
    fast = _read_eyelink(path)
    assert_same_recording(fast, general)
    assert len(fast.frame_sync) == schedule.n_frames
    assert spy.sample_lines == 0 and spy.frame_messages < 30  # (the set-up messages before the video)


def test_the_comparison_sees_a_difference(tmp_path):
    # A reader that rounds one value differently, or loses the sign of -0.0, does not pass as the same.
    path = _write(tmp_path, random_asc(0))
    fast, general = read_both(path)
    changed = fast.samples.copy()
    column = changed.columns[2]
    changed.loc[changed[column].first_valid_index(), column] = np.nextafter(changed[column].dropna().iloc[0], np.inf)
    with pytest.raises(AssertionError):
        _assert_same_column("samples", column, changed[column], general.samples[column])
    with pytest.raises(AssertionError):
        _assert_same_column("samples", "x", pd.Series([-0.0]), pd.Series([0.0]))
    with pytest.raises(AssertionError, match=re.escape("samples.x")):
        _assert_same_column("samples", "x", pd.Series([np.nan, 1.0]), pd.Series([1.0, np.nan]))
