"""The VR (3D animation) schedule, checked from the files the stage wrote for protocols/paper.yaml."""

from __future__ import annotations

from collections import Counter
from itertools import product

import numpy as np
import pytest

STEPS = 125  # 5 s at 0.04 s
# The paper's voice lines (section 3.1.2), copied here by hand.
LINES = {
    "standing": "I am so happy to be with you",
    "conversation_first": "I had a math exam today, and it was very difficult",
    "conversation_reply": "You have studied a lot for that. I hope you get a good score",
    "pointing": "Hey, look at him, look at him",
    "waving": "Hey, look at me over here",
    "crossed_arms": "I am so bored; no one pays attention to me",
}
# The paper's characteristic codes (section 3.1.3.2), as its table lists them: code, then the activities.
PAPER_TABLE = ((1, "standing"), (2, "moving_left moving_right"), (3, "moving_forward"), (4, "waving"))
PAPER_TABLE += ((5, "crossed_arms"), (6, "conversation"), (8, "pointing"))
CODES = {activity: code for code, activities in PAPER_TABLE for activity in activities.split()}


def column(data: dict, name: str) -> np.ndarray:
    return data["features"][:, :, data["meta"]["feature_names"].index(name)]


def at(data: dict, name: str, fraction: float) -> np.ndarray:
    """A feature at ``fraction`` of every situation, shape (situations, 3)."""
    values = column(data, name)
    return values[np.arange(len(values) // STEPS) * STEPS + int(fraction * STEPS)]


def kind(activity: str) -> str:
    return "moving" if activity.startswith("moving") else activity


def test_shapes_and_metadata(paper_vr):
    assert paper_vr["features"].shape == (120 * STEPS, 3, 6)
    assert paper_vr["meta"]["feature_names"] == [
        "presence",
        "distance_m",
        "characteristic",
        "talking",
        "pointed_at_by",
        "angle_deg",
    ]
    assert paper_vr["meta"]["target_names"] == ["person_1", "person_2", "person_3"]
    assert paper_vr["meta"]["rate_hz"] == 25.0
    assert Counter(paper_vr["situation"].tolist()) == {s: STEPS for s in range(120)}
    events = paper_vr["events"]
    assert len(events) == 120 and events["end_s"].iloc[-1] == 600.0  # 10 minutes


def test_twenty_standing_permutations_of_six_situations(paper_vr):
    # The arrangement at the end of each situation: who stands, near or far.
    present = at(paper_vr, "presence", 0.99) > 0
    distance = at(paper_vr, "distance_m", 0.99)
    arrangement = [
        tuple(("near" if d == 1.5 else "far" if d == 3.0 else "?") if p else None for p, d in zip(row_p, row_d))
        for row_p, row_d in zip(present, distance)
    ]
    blocks = [arrangement[q * 6 : (q + 1) * 6] for q in range(20)]
    assert all(len(set(block)) == 1 for block in blocks)
    shown = [block[0] for block in blocks]
    assert len(set(shown)) == 20
    two = [a for a in shown if a.count(None) == 1]
    three = [a for a in shown if None not in a]
    assert len(two) == 12 and len(three) == 8
    # Every choice of two places x near/far, and every near/far of three.
    expected_two = {
        tuple(d[slots.index(k)] if k in slots else None for k in range(3))
        for slots in ((0, 1), (0, 2), (1, 2))
        for d in product(("near", "far"), repeat=2)
    }
    assert set(two) == expected_two
    assert set(three) == set(product(("near", "far"), repeat=3))
    assert paper_vr["events"]["permutation_id"].nunique() == 20


def test_actions_are_balanced_across_people(paper_vr):
    events = paper_vr["events"]
    for person in (1, 2, 3):
        activities = events[f"person_{person}_activity"]
        counts = Counter(kind(a) for a in activities if a != "absent")
        # Each person is in 16 permutations x 6 situations = 96, and does each of the six kinds 16 times.
        assert counts == {k: 16 for k in ("standing", "waving", "crossed_arms", "conversation", "pointing", "moving")}
        moves = Counter(a for a in activities if a.startswith("moving"))
        assert moves["moving_forward"] == 8 and moves["moving_left"] + moves["moving_right"] == 8


def test_silent_and_spoken_are_balanced(paper_vr):
    events = paper_vr["events"]
    for person in (1, 2, 3):
        activity = events[f"person_{person}_activity"]
        speech = events[f"person_{person}_speech"]
        for name in ("standing", "waving", "crossed_arms", "pointing"):
            lines = speech[activity == name]
            assert (lines == "").sum() == (lines == LINES[name]).sum() == 8, (person, name)
        assert set(speech[activity.str.startswith("moving")]) == {""}
        assert set(speech[activity == "absent"]) == {""}


def test_conversations_pair_two_people_with_the_papers_lines(paper_vr):
    events = paper_vr["events"]
    activity = events[[f"person_{k}_activity" for k in (1, 2, 3)]].to_numpy()
    speech = events[[f"person_{k}_speech" for k in (1, 2, 3)]].to_numpy()
    talks = activity == "conversation"
    assert set(talks.sum(axis=1)) <= {0, 2}
    assert talks.sum(axis=1).astype(bool).sum() == 24
    for row in np.flatnonzero(talks.any(axis=1)):
        assert sorted(speech[row][talks[row]]) == sorted([LINES["conversation_first"], LINES["conversation_reply"]])
    openers = Counter(np.nonzero(talks & (speech == LINES["conversation_first"]))[1].tolist())
    assert openers == {0: 8, 1: 8, 2: 8}


def test_features_follow_the_events(paper_vr):
    events = paper_vr["events"]
    # At 75 % of a situation every arrival (at most 2 s = 40 %) is over and a move is at its far point.
    code = at(paper_vr, "characteristic", 0.75)
    presence = at(paper_vr, "presence", 0.75)
    for person in range(3):
        activity = events[f"person_{person + 1}_activity"].to_numpy()
        expected = np.array([CODES.get(a, 0) for a in activity])
        assert np.array_equal(code[:, person], expected), person
        assert np.array_equal(presence[:, person] > 0, activity != "absent")
    # Talking: some talking in the situation exactly when there is a voice line.
    talking = column(paper_vr, "talking").reshape(120, STEPS, 3).max(axis=1)
    spoken = events[[f"person_{k}_speech" for k in (1, 2, 3)]].to_numpy() != ""
    assert np.array_equal(talking > 0, spoken)
    assert np.array_equal(events[[f"person_{k}_talking" for k in (1, 2, 3)]].to_numpy() == 1, spoken)


def test_pointed_at_by_counts_the_pointers(paper_vr):
    events = paper_vr["events"]
    pointed = at(paper_vr, "pointed_at_by", 0.75)
    targets = events[[f"person_{k}_pointing_at" for k in (1, 2, 3)]].to_numpy()
    activity = events[[f"person_{k}_activity" for k in (1, 2, 3)]].to_numpy()
    assert np.array_equal(targets != "", activity == "pointing")
    for person in range(3):
        name = f"person_{person + 1}"
        assert np.array_equal(pointed[:, person], (targets == name).sum(axis=1))
        assert not np.any(targets[:, person] == name)  # nobody points at himself
        pointed_at = activity[:, person][(targets == name).any(axis=1)]
        assert np.all(pointed_at != "absent")
    assert column(paper_vr, "pointed_at_by").max() == 2  # both others point at one person somewhere
    # Who is pointed at is spread evenly: 48 pointings, 16 at each person.
    assert Counter(targets[targets != ""].tolist()) == {"person_1": 16, "person_2": 16, "person_3": 16}


def test_permutation_changes_are_walked(paper_vr):
    events = paper_vr["events"]
    angle = column(paper_vr, "angle_deg")
    presence = column(paper_vr, "presence")
    code = column(paper_vr, "characteristic")
    seen = Counter()
    for s in range(120):
        for person in range(3):
            transition = events[f"person_{person + 1}_transition"].iloc[s]
            seen[transition] += 1
            first = s * STEPS
            if transition == "":
                continue
            assert s % 6 == 0, "only when a permutation starts"
            if transition == "enters":
                assert abs(angle[first, person]) == 90.0 and code[first, person] == 7  # outside the field of view
                assert presence[first - 1, person] == 0
            elif transition == "exits":
                assert abs(angle[first + 49, person]) == 90.0 and code[first, person] == 7
                assert presence[first + 50, person] == 0
            else:
                assert code[first, person] == 3  # stepping forward or back
    assert seen["enters"] > 0 and seen["exits"] > 0 and seen["steps_forward"] + seen["steps_back"] > 0


def test_motion_is_smooth_while_present(paper_vr):
    present = column(paper_vr, "presence") > 0
    both = present[1:] & present[:-1]
    angle = np.abs(np.diff(column(paper_vr, "angle_deg"), axis=0))[both]
    distance = np.abs(np.diff(column(paper_vr, "distance_m"), axis=0))[both]
    # Hand bounds: the longest walk is 90 deg (from 90 to the place at 0) in 50 steps:
    # 1.875 x 90 / 50 = 3.375 deg. Distance: near <-> far is 1.5 m in 50 steps (0.056 m a step); a
    # forward move of 0.75 m takes 30 % of what is left of a situation after an arrival (0.3 x 75
    # steps): 1.875 x 0.75 / 22.5 = 0.0625 m.
    assert 1.0 < angle.max() <= 3.38
    assert 0.01 < distance.max() <= 0.0626


def test_moves_go_out_and_come_back(paper_vr):
    events = paper_vr["events"]
    angle = column(paper_vr, "angle_deg").reshape(120, STEPS, 3)
    distance = column(paper_vr, "distance_m").reshape(120, STEPS, 3)
    places = (-45.0, 0.0, 45.0)
    # From 2 s on (after any arrival), a move holds its far point somewhere.
    angle, distance = angle[:, 50:], distance[:, 50:]
    for person in range(3):
        activity = events[f"person_{person + 1}_activity"].to_numpy()
        for s in np.flatnonzero(activity == "moving_left"):
            assert angle[s, :, person].min() == pytest.approx(places[person] - 10, abs=1e-3)
            assert angle[s, -1, person] == pytest.approx(places[person], abs=1e-3)
        for s in np.flatnonzero(activity == "moving_right"):
            assert angle[s, :, person].max() == pytest.approx(places[person] + 10, abs=1e-3)
        for s in np.flatnonzero(activity == "moving_forward"):
            base = distance[s, -1, person]
            assert distance[s, :, person].min() == pytest.approx(base - 0.75, abs=1e-3)


def test_positions_table(paper_vr):
    positions = paper_vr["positions"]
    assert len(positions) == 120 * STEPS * 3
    assert list(positions.columns) == ["frame", "time_s", "target", "present", "angle_deg", "distance_m"]
    assert np.array_equal(positions["present"].to_numpy().reshape(-1, 3), column(paper_vr, "presence") > 0)
    assert np.allclose(positions["angle_deg"].to_numpy().reshape(-1, 3), column(paper_vr, "angle_deg"), atol=1e-4)
    assert positions["time_s"].iloc[3 * 25] == pytest.approx(1.0)
