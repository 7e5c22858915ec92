"""The first stages end to end on a tiny protocol: same seed, same bytes."""

from pathlib import Path

from study.protocol import load_protocol
from study.runner import run_protocol

TINY = """\
name: tiny
seed: {seed}
paths: {{runs: {runs}}}
experiments:
  screen:
    schedule: {{scenarios_by_people: {{2: 2, 3: 4, 4: 2}}}}
    stimuli: {{render: false, voices: false}}
    participants: {{count: 2}}
    window_sizes: [12]
  vr:
    schedule: {{permutations: 2}}
    stimuli: {{render: false, voices: false}}
    participants: {{count: 2}}
    window_sizes: [30]
models: {{folds: 3}}
"""


def _files(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != "manifest.json"
    }


def _run(tmp_path: Path, seed: int, runs: str) -> Path:
    path = tmp_path / f"{runs}.yaml"
    path.write_text(TINY.format(seed=seed, runs=runs))
    reports = run_protocol(load_protocol(path), until="dataset")
    assert [r.stage for r in reports] == ["schedule", "stimuli", "participants", "dataset"]
    return tmp_path / runs / "tiny"


def test_same_protocol_gives_byte_identical_schedule_and_dataset(tmp_path):
    first, second, other = _run(tmp_path, 5, "a"), _run(tmp_path, 5, "b"), _run(tmp_path, 6, "c")
    for stage in ("schedule", "stimuli", "participants", "dataset"):
        files = _files(first / stage)
        assert files, stage
        assert files == _files(second / stage), f"{stage} differs between two runs of one protocol"
    # Another seed changes what is random (participants), never the paper's layout.
    assert _files(first / "participants") != _files(other / "participants")
    assert sorted(_files(first / "dataset")) == ["screen_w12.npz", "vr_w30.npz"]


def test_rerun_with_nothing_changed_skips_every_stage(tmp_path):
    _run(tmp_path, 5, "a")
    reports = run_protocol(load_protocol(tmp_path / "a.yaml"), until="dataset")
    assert [r.status for r in reports] == ["skipped", "skipped", "skipped", "skipped"]


def test_every_file_a_stage_writes_is_declared_and_every_declared_file_is_written(tmp_path):
    from study.context import missing_files, undeclared_files
    from study.runner import published_files

    run = _run(tmp_path, 5, "a")
    for stage in ("schedule", "stimuli", "participants", "dataset"):
        declared = published_files(stage)
        assert undeclared_files(run / stage, declared) == [], stage
        assert missing_files(run / stage, declared) == [], stage
    # The check itself: a stray file is seen, and so is a declared file that is missing.
    (run / "dataset" / "notes.txt").write_text("x")
    assert undeclared_files(run / "dataset", published_files("dataset")) == ["notes.txt"]
    for path in (run / "dataset").glob("*.npz"):
        path.unlink()
    assert missing_files(run / "dataset", published_files("dataset")) == ["<e>_w<m>.npz"]
