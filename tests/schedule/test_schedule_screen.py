"""The screen (2D animation) schedule, checked from the files the stage wrote for protocols/paper.yaml."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from study.schedule import ScreenScheduleConfig, build_screen_schedule, project_to_screen
from study.seeds import make_rng

FPS = 24
SCENARIO_FRAMES = 120  # 5 s x 24 fps


def column(data: dict, name: str) -> np.ndarray:
    """One feature for every frame and person, found by its name in meta.json."""
    return data["features"][:, :, data["meta"]["feature_names"].index(name)]


def scenario_ends(data: dict) -> np.ndarray:
    """The last frame of every scenario, from situation.npy: walks and steps are over by then."""
    situation = data["situation"]
    return np.flatnonzero(np.r_[situation[1:] != situation[:-1], True])


def walk_onsets(data: dict) -> list[tuple[int, int, int]]:
    """(first frame, person, movement code) of every entry and exit."""
    movement = column(data, "movement")
    before = np.vstack([np.zeros((1, movement.shape[1])), movement[:-1]])
    frames, persons = np.nonzero((movement != 0) & (movement != before))
    return [(int(f), int(p), int(movement[f, p])) for f, p in zip(frames, persons)]


def test_shapes_and_metadata(paper_screen):
    assert paper_screen["features"].shape == (128 * SCENARIO_FRAMES, 4, 7)
    assert paper_screen["features"].dtype == np.float32
    assert paper_screen["meta"]["feature_names"] == [
        "presence",
        "distance_m",
        "waving",
        "pointing",
        "talking",
        "angle_deg",
        "movement",
    ]
    assert paper_screen["meta"]["target_names"] == ["person_1", "person_2", "person_3", "person_4", "box"]
    assert paper_screen["meta"]["rate_hz"] == FPS
    counts = Counter(paper_screen["situation"].tolist())
    assert sorted(counts) == list(range(128)) and set(counts.values()) == {SCENARIO_FRAMES}
    assert len(paper_screen["events"]) == 128
    assert paper_screen["events"]["end_s"].iloc[-1] == 640.0


def test_people_per_scenario(paper_screen):
    ends = scenario_ends(paper_screen)
    people = column(paper_screen, "presence")[ends].sum(axis=1).astype(int)
    assert Counter(people.tolist()) == {3: 64, 2: 32, 4: 32}
    assert people.tolist() == paper_screen["events"]["people"].tolist()


def test_people_change_only_at_5_plus_10n(paper_screen):
    presence = column(paper_screen, "presence")[scenario_ends(paper_screen)] > 0
    # Scenario 2m+1 starts at 10m + 5 s: exactly one person enters or leaves there ...
    for k in range(1, 128, 2):
        assert np.sum(presence[k] != presence[k - 1]) == 1, f"scenario {k}"
    # ... and nobody at 10 n s, where scenario 2m starts.
    for k in range(2, 128, 2):
        assert np.array_equal(presence[k], presence[k - 1]), f"scenario {k}"


def test_walks_start_at_5_plus_10n_and_last_their_duration(paper_screen):
    onsets = walk_onsets(paper_screen)
    times = sorted(f / FPS for f, _, _ in onsets)
    assert times == [5.0 + 10 * n for n in range(64)]
    movement = column(paper_screen, "movement")
    for frame, person, code in onsets:
        run = movement[frame:, person]
        length = int(np.argmax(run != code))
        assert length == (48 if code in (1, 3) else 24)  # slow 2 s, fast 1 s


def test_slow_and_fast_are_balanced(paper_screen):
    codes = Counter(code for _, _, code in walk_onsets(paper_screen))
    # 1/2: entering slow/fast, 3/4: leaving slow/fast.
    assert codes == {1: 16, 2: 16, 3: 16, 4: 16}
    per_person = Counter((person, code) for _, person, code in walk_onsets(paper_screen))
    for person in range(4):
        assert abs(per_person[(person, 1)] - per_person[(person, 2)]) <= 1
        assert abs(per_person[(person, 3)] - per_person[(person, 4)]) <= 1


def test_activities_change_only_at_10n_or_with_a_walk(paper_screen):
    movement = column(paper_screen, "movement")
    walking_changes = np.vstack([np.zeros((1, 4), bool), movement[1:] != movement[:-1]])
    block_starts = np.zeros(movement.shape[0], bool)
    block_starts[:: 2 * SCENARIO_FRAMES] = True
    for name in ("waving", "pointing", "talking"):
        values = column(paper_screen, name)
        changed = np.vstack([np.zeros((1, 4), bool), values[1:] != values[:-1]])
        unexplained = changed & ~walking_changes & ~block_starts[:, None]
        assert not unexplained.any(), f"{name} changes at frames {np.argwhere(unexplained)[:3].tolist()}"
        # There are changes at 10 n s, so the check above has something to look at.
        assert (changed & block_starts[:, None]).sum() > 20


def test_distance_steps_start_at_10n(paper_screen):
    distance = column(paper_screen, "distance_m")
    standing = (column(paper_screen, "presence") > 0) & (column(paper_screen, "movement") == 0)
    moving = standing[1:] & standing[:-1] & (distance[1:] != distance[:-1])
    frames = np.nonzero(moving)[0] + 1
    offset_s = (frames % (2 * SCENARIO_FRAMES)) / FPS
    assert len(frames) > 0 and offset_s.max() <= 1.0  # distance_change_s after 10 n s


def _settled(paper_screen) -> dict[str, np.ndarray]:
    ends = scenario_ends(paper_screen)
    present = column(paper_screen, "presence")[ends] > 0
    distance = column(paper_screen, "distance_m")[ends]
    return {
        "present": present,
        "near": np.isclose(distance, 1.5),
        "far": np.isclose(distance, 3.0),
        **{name: column(paper_screen, name)[ends] > 0 for name in ("waving", "pointing", "talking")},
    }


@pytest.mark.parametrize("activity", ["near", "waving", "pointing", "talking"])
def test_each_activity_has_both_options_equally_often(paper_screen, activity):
    state = _settled(paper_screen)
    present = state["present"]
    if activity == "near":
        assert np.array_equal(state["near"] | state["far"], present)
    on = (state[activity] & present).sum(axis=0)
    off = (~state[activity] & present).sum(axis=0)
    # 384 person-scenarios in all: exactly half each way, and half for each person (odd totals split 1 apart).
    assert on.sum() == off.sum() == 192
    assert np.all(np.abs(on - off) <= 1), (on, off)


def test_events_table_matches_the_features(paper_screen):
    state = _settled(paper_screen)
    events = paper_screen["events"]
    for person in range(4):
        prefix = f"person_{person + 1}_"
        assert np.array_equal(events[prefix + "distance"].to_numpy() == "near", state["near"][:, person])
        assert np.array_equal(events[prefix + "distance"].to_numpy() == "", ~state["present"][:, person])
        for name in ("waving", "pointing", "talking"):
            assert np.array_equal(events[prefix + name].to_numpy() == 1, state[name][:, person])
        assert set(events[prefix + "speech"]) == {""}  # the paper gives the 2D clip no voice lines
    # A scenario's activity holds for its whole 10-second block (only walks are in between).
    first, second = slice(0, 128, 2), slice(1, 128, 2)
    both = state["present"][first] & state["present"][second]
    for name in ("near", "waving", "pointing", "talking"):
        assert np.array_equal(state[name][first][both], state[name][second][both])


def test_motion_is_smooth_while_present(paper_screen):
    present = column(paper_screen, "presence") > 0
    both = present[1:] & present[:-1]
    angle = np.abs(np.diff(column(paper_screen, "angle_deg"), axis=0))[both]
    distance = np.abs(np.diff(column(paper_screen, "distance_m"), axis=0))[both]
    # Hand bound: the longest walk is from just off screen (88.4 deg for a near person with the
    # default camera) to a place at 30 deg in the 24 frames of a fast walk; a minimum-jerk ramp's
    # steepest step is 1.875 x distance / frames = 1.875 x 58.4 / 24 = 4.57 deg.
    assert angle.max() <= 4.6
    assert angle.max() > 1.0  # people do walk
    # The near/far step: 1.5 m over 24 frames: 1.875 x 1.5 / 24 = 0.117 m.
    assert distance.max() <= 0.118


def test_entering_people_come_from_outside_the_frame(paper_screen):
    positions = paper_screen["positions"]
    boxes = positions[["x_min_px", "y_min_px", "x_max_px", "y_max_px"]].to_numpy().reshape(-1, 5, 4)
    angle = positions["angle_deg"].to_numpy().reshape(-1, 5)
    movement = column(paper_screen, "movement")
    for frame, person, code in walk_onsets(paper_screen):
        if code in (1, 2):
            assert not boxes[frame, person].any() and abs(angle[frame, person]) > 80  # empty box: off frame
            assert boxes[frame + (48 if code == 1 else 24), person].any()  # and arrived
        else:
            last = frame + int(np.argmax(movement[frame:, person] != code)) - 1
            assert not boxes[last, person].any() and abs(angle[last, person]) > 80


def test_positions_table(paper_screen):
    positions = paper_screen["positions"]
    n_frames = paper_screen["features"].shape[0]
    assert len(positions) == n_frames * 5
    assert positions["target"].iloc[:5].tolist() == ["person_1", "person_2", "person_3", "person_4", "box"]
    people = positions[positions["target"] != "box"]
    assert np.array_equal(people["present"].to_numpy().reshape(-1, 4), column(paper_screen, "presence") > 0)
    assert np.allclose(people["angle_deg"].to_numpy().reshape(-1, 4), column(paper_screen, "angle_deg"), atol=1e-4)
    assert np.allclose(people["distance_m"].to_numpy().reshape(-1, 4), column(paper_screen, "distance_m"), atol=1e-5)
    box = positions[positions["target"] == "box"]
    assert box["present"].all() and set(box["angle_deg"]) == {0.0}
    # Cube of 0.5 m at 2 m: 150 px wide and tall, centred at x = 960, feet at 540 + 600 x 1.2 / 2 = 900.
    assert box[["x_min_px", "y_min_px", "x_max_px", "y_max_px"]].drop_duplicates().to_numpy().tolist() == [
        [885, 750, 1035, 900]
    ]
    np.testing.assert_allclose(positions["time_s"].iloc[5 * 24], 1.0)


def test_boxes_of_standing_people_do_not_overlap(paper_screen):
    positions = paper_screen["positions"]
    boxes = positions[["x_min_px", "y_min_px", "x_max_px", "y_max_px"]].to_numpy().reshape(-1, 5, 4)
    standing = np.hstack(
        [
            (column(paper_screen, "presence") > 0) & (column(paper_screen, "movement") == 0),
            np.ones((len(boxes), 1), bool),
        ]
    )
    for a in range(5):
        for b in range(a + 1, 5):
            both = standing[:, a] & standing[:, b]
            overlap_x = np.minimum(boxes[:, a, 2], boxes[:, b, 2]) > np.maximum(boxes[:, a, 0], boxes[:, b, 0])
            overlap_y = np.minimum(boxes[:, a, 3], boxes[:, b, 3]) > np.maximum(boxes[:, a, 1], boxes[:, b, 1])
            assert not (both & overlap_x & overlap_y).any(), (a, b)


def test_near_people_are_larger_and_lower(paper_screen):
    positions = paper_screen["positions"]
    on_frame = positions["x_max_px"] > positions["x_min_px"]  # walkers wholly off the frame have an empty box
    standing = positions[(positions["target"] != "box") & positions["present"] & on_frame]
    height = standing["y_max_px"] - standing["y_min_px"]
    near = np.isclose(standing["distance_m"], 1.5)
    far = np.isclose(standing["distance_m"], 3.0)
    assert height[near].min() > height[far].max()
    assert standing["y_max_px"][near].min() > standing["y_max_px"][far].max()


def test_projection_by_hand():
    config = ScreenScheduleConfig()
    # 30 deg: x = 960 + 30 x 1920 / 160 = 1320; 0.5 m at 1.5 m = 200 px wide; feet at 540 + 600 x 1.2 / 1.5
    # = 1020; 1.75 m tall = 700 px. Far (3 m) at -60 deg: x = 240, 100 px wide, feet 780, 350 px tall.
    boxes = project_to_screen(np.array([30.0, -60.0]), np.array([1.5, 3.0]), 0.5, 1.75, config)
    assert boxes.tolist() == [[1220, 320, 1420, 1020], [190, 430, 290, 780]]
    # Wholly right of the frame: the empty box.
    assert project_to_screen(np.array([95.0]), np.array([1.5]), 0.5, 1.75, config).tolist() == [[0, 0, 0, 0]]


def test_trimmed_to_the_papers_15342_frames():
    config = ScreenScheduleConfig(n_frames=15342)
    schedule = build_screen_schedule(config, make_rng(5, "screen"))
    assert schedule.features.shape[0] == 15342 == len(schedule.situation)
    assert len(schedule.positions) == 15342 * 5
    assert len(schedule.events) == 128 and schedule.events["end_s"].iloc[-1] == 15342 / 24


@pytest.mark.parametrize(
    ("counts", "expected"),
    [
        ({2: 4, 3: 8, 4: 4}, {2: 4, 3: 8, 4: 4}),  # the demo
        ({3: 3, 4: 2}, {3: 3, 4: 2}),  # odd total: one odd count
        ({2: 1, 3: 2, 4: 1}, {2: 1, 3: 2, 4: 1}),  # two odd counts take the lone first and last scenarios
    ],
)
def test_other_people_counts(counts, expected):
    schedule = build_screen_schedule(ScreenScheduleConfig(scenarios_by_people=counts), make_rng(1, "screen"))
    presence = schedule.features[:, :, 0]
    ends = np.flatnonzero(np.r_[schedule.situation[1:] != schedule.situation[:-1], True])
    assert Counter(presence[ends].sum(axis=1).astype(int).tolist()) == expected
