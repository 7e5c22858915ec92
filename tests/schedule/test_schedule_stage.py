"""The schedule stage: what it writes, determinism, the demo protocol, and refused configurations."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from study.errors import ProtocolError
from study.protocol import load_protocol
from study.schedule import ScreenScheduleConfig, VRScheduleConfig, load_schedules
from study.schedule._balance import balanced_flags, balanced_labels

from _schedule_files import protocol_slice, read_written, run_stage

FILES = {"features.npy", "situation.npy", "positions.csv", "events.csv", "meta.json"}


def test_writes_both_experiments_with_a_summary(paper_stage):
    folder, _, summary = paper_stage
    assert {p.name for p in folder.iterdir()} == {"screen", "vr"}
    for experiment in ("screen", "vr"):
        assert {p.name for p in (folder / experiment).iterdir()} == FILES
    assert summary == "screen: 15360 frames, 128 scenarios; vr: 15000 steps, 120 situations"


def test_load_schedules_round_trip(paper_stage):
    folder, _, _ = paper_stage
    schedules = load_schedules(folder)
    assert sorted(schedules) == ["screen", "vr"]
    raw = read_written(folder / "screen")
    np.testing.assert_array_equal(schedules["screen"].features, raw["features"])
    assert schedules["screen"].n_frames == 15360 and schedules["vr"].rate_hz == 25.0
    assert schedules["vr"].events.equals(read_written(folder / "vr")["events"])


def _bytes(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_config_and_seed_give_identical_bytes(paper_stage, tmp_path):
    folder, config, _ = paper_stage
    _, seed = protocol_slice("paper")
    run_stage(config, tmp_path / "again", seed)
    first, second = _bytes(folder), _bytes(tmp_path / "again")
    assert first.keys() == second.keys() and len(first) == 10
    for name in first:
        assert first[name] == second[name], name


def test_another_seed_gives_another_schedule(paper_stage, tmp_path):
    folder, config, _ = paper_stage
    _, seed = protocol_slice("paper")
    run_stage(config, tmp_path / "other", seed + 1)
    for experiment in ("screen", "vr"):
        a = (folder / experiment / "events.csv").read_bytes()
        b = (tmp_path / "other" / experiment / "events.csv").read_bytes()
        assert a != b


def test_each_experiment_depends_only_on_its_own_section(paper_stage, tmp_path):
    folder, config, _ = paper_stage
    _, seed = protocol_slice("paper")
    run_stage({"vr": config["vr"]}, tmp_path / "vr_only", seed)
    assert (tmp_path / "vr_only" / "vr" / "features.npy").read_bytes() == (folder / "vr" / "features.npy").read_bytes()


def test_demo_protocol(tmp_path):
    config, seed = protocol_slice("demo")
    summary = run_stage(config, tmp_path, seed)
    screen, vr = read_written(tmp_path / "screen"), read_written(tmp_path / "vr")
    ends = np.flatnonzero(np.r_[screen["situation"][1:] != screen["situation"][:-1], True])
    people = screen["features"][ends, :, 0].sum(axis=1).astype(int)
    assert Counter(people.tolist()) == {2: 4, 3: 8, 4: 4}
    assert screen["features"].shape == (16 * 120, 4, 7)
    assert vr["features"].shape == (24 * 125, 3, 6)
    # The first four canonical permutations: two with two people, two with three.
    present = vr["features"][np.arange(0, 24, 6) * 125 + 124, :, 0].sum(axis=1)
    assert sorted(present.tolist()) == [2, 2, 3, 3]
    # Each person's actions are balanced within his own situations.
    for person in (1, 2, 3):
        activity = vr["events"][f"person_{person}_activity"]
        counts = Counter("moving" if a.startswith("moving") else a for a in activity if a != "absent")
        assert len(set(counts.values())) == 1 and len(counts) == 6, counts
    assert summary == "screen: 1920 frames, 16 scenarios; vr: 3000 steps, 24 situations"


@pytest.mark.parametrize(
    ("model", "values", "message"),
    [
        (ScreenScheduleConfig, {"scenarios_by_people": {1: 1, 2: 1, 3: 1, 4: 1}}, "4 people counts have an odd number"),
        (ScreenScheduleConfig, {"scenarios_by_people": {2: 1, 3: 1, 4: 1}}, "but at most 1 can with 3 scenarios"),
        (ScreenScheduleConfig, {"scenarios_by_people": {3: 0}}, "at least one scenario"),
        (ScreenScheduleConfig, {"scenarios_by_people": {5: 2}}, "less than or equal to 4"),
        (ScreenScheduleConfig, {"n_frames": 15361}, "n_frames must be <= 15360"),
        (ScreenScheduleConfig, {"person_angles_deg": [-60, 60]}, "the screen layout has 4 people, got 2"),
        (ScreenScheduleConfig, {"near_m": 3, "far_m": 2}, "far_m must be larger than near_m"),
        (ScreenScheduleConfig, {"slow_walk_s": 6}, "must fit inside one scenario"),
        (ScreenScheduleConfig, {"focal_px": 900}, "a near person's feet are on the frame"),
        (ScreenScheduleConfig, {"colour": "red"}, "Extra inputs are not permitted"),
        (VRScheduleConfig, {"permutations": 21}, "there are 20 standing permutations, got 21"),
        (VRScheduleConfig, {"person_angles_deg": [0]}, "the VR layout has 3 people, got 1"),
        (VRScheduleConfig, {"move_forward_m": 1.5}, "move_forward_m must be smaller than near_m"),
        (VRScheduleConfig, {"walk_s": 3}, r"walk_s must be <= situation_s / 2 \(2.5\)"),
        (VRScheduleConfig, {"step_s": 0.03}, "whole number of at least 10 steps, got 166.667"),
        (VRScheduleConfig, {"enter_angle_deg": 50}, "enter_angle_deg must lie beyond every place and move"),
    ],
)
def test_refused_configurations(model, values, message):
    with pytest.raises(ValidationError, match=message):
        model.model_validate(values)


def test_a_bad_schedule_key_in_a_protocol_names_file_and_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "name: bad\nseed: 1\nexperiments:\n  screen:\n    schedule:\n"
        "      scenarios_by_people: {2: 1, 3: 1, 4: 1, 1: 1}\n"
    )
    with pytest.raises(ProtocolError, match=r"bad\.yaml:\d+: experiments\.screen\.schedule: scenarios_by_people: 4"):
        load_protocol(path)


def test_balanced_flags_by_hand():
    rng = np.random.default_rng(3)
    # Person a: weights 2, 2, 1, 1 (total 6, half 3); person b: 1, 2 (total 3: 1 or 2 on A).
    weights = [2, 2, 1, 1, 1, 2]
    groups = ["a", "a", "a", "a", "b", "b"]
    for _ in range(20):
        flags = balanced_flags(weights, groups, rng)
        on_a = np.dot(flags[:4], weights[:4])
        on_b = np.dot(flags[4:], weights[4:])
        assert on_a == 3 and on_b in (1, 2)
    # Two odd groups in one stratum take the extra unit on opposite sides: 3 + 3 = 6 = 2 x 3.
    flags = balanced_flags([1, 1, 1, 1, 1, 1], ["x", "x", "x", "y", "y", "y"], rng)
    assert flags.sum() == 3 and {flags[:3].sum(), flags[3:].sum()} == {1, 2}


def test_balanced_labels_counts():
    labels = balanced_labels(7, ["a", "b", "c"], np.random.default_rng(0))
    assert sorted(Counter(labels).values()) == [2, 2, 3]
