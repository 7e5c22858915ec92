"""Counterbalancing: Williams designs, video orders per group, recorded statement orders."""

from __future__ import annotations

from collections import Counter
from itertools import permutations

import numpy as np
import pytest

from study.survey import assign, plan_assignments, planned_codes, sequence_label, williams_design

ITEMS = [f"s{i}" for i in range(1, 11)]


@pytest.mark.parametrize("k", [2, 3, 4, 5, 6])
def test_williams_design_is_balanced(k):
    design = williams_design(k)
    rows = len(design)
    assert rows == (k if k % 2 == 0 else 2 * k)
    # Every row is an order of all k conditions.
    assert all(sorted(row) == list(range(k)) for row in design.tolist())
    # Each condition equally often in each position: once per position in each square.
    for position in range(k):
        assert Counter(design[:, position].tolist()) == {c: rows // k for c in range(k)}
    # Each ordered pair of distinct conditions adjacent equally often.
    adjacent = Counter((a, b) for row in design.tolist() for a, b in zip(row, row[1:], strict=False))
    expected = rows * (k - 1) // (k * (k - 1))
    assert adjacent == {pair: expected for pair in permutations(range(k), 2)}


def test_williams_design_hand_checked():
    # Williams (1949) for 3 treatments: the square and its mirror.
    assert williams_design(3).tolist() == [[0, 1, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0], [0, 2, 1], [1, 0, 2]]
    with pytest.raises(ValueError, match="at least 2 conditions"):
        williams_design(1)


def test_paper_design_36_respondents_18_ab_18_ba_balanced_within_groups():
    plan = plan_assignments({"expert": 12, "novice": 24}, ["screen", "vr"], ITEMS, seed=20240601)
    assert len(plan) == 36
    assert Counter(a.sequence for a in plan) == {"AB": 18, "BA": 18}
    assert Counter((a.group, a.sequence) for a in plan) == {
        ("expert", "AB"): 6,
        ("expert", "BA"): 6,
        ("novice", "AB"): 12,
        ("novice", "BA"): 12,
    }
    # AB means the screen-trained video first.
    for a in plan:
        assert a.conditions == (("screen", "vr") if a.sequence == "AB" else ("vr", "screen"))


def test_statement_orders_are_permutations_that_vary_and_repeat_from_the_seed():
    plan = plan_assignments({"expert": 12, "novice": 24}, ["screen", "vr"], ITEMS, seed=5)
    orders = [order for a in plan for order in a.permutations]
    assert len(orders) == 72
    assert all(sorted(order) == sorted(ITEMS) for order in orders)
    # 72 draws of 10! orders: all distinct (a collision has probability ~1e-3).
    assert len(set(orders)) == 72
    # The two videos of one respondent are shuffled separately.
    assert all(a.permutations[0] != a.permutations[1] for a in plan)
    # Each statement shows up first for someone: the order really is shuffled, not rotated.
    assert {order[0] for order in orders} == set(ITEMS)
    again = plan_assignments({"expert": 12, "novice": 24}, ["screen", "vr"], ITEMS, seed=5)
    assert again == plan
    other = plan_assignments({"expert": 12, "novice": 24}, ["screen", "vr"], ITEMS, seed=6)
    assert [a.permutations for a in other] != [a.permutations for a in plan]
    # The order depends on the code, not on how many respondents came before.
    alone = assign("N07", "novice", 6, ["screen", "vr"], ITEMS, seed=5)
    assert alone == next(a for a in plan if a.code == "N07")


def test_k_conditions_dealt_in_williams_rows_per_group():
    conditions = ["a", "b", "c"]
    plan = plan_assignments({"expert": 6, "novice": 12}, conditions, ITEMS, seed=1)
    experts = [a.sequence for a in plan if a.group == "expert"]
    assert experts == [sequence_label(row) for row in williams_design(3).tolist()]
    novices = Counter(a.sequence for a in plan if a.group == "novice")
    assert novices == {label: 2 for label in ("ABC", "BCA", "CAB", "CBA", "ACB", "BAC")}


def test_planned_codes():
    assert planned_codes({"expert": 12, "novice": 2})[11] == ("E12", "expert", 11)
    assert [c for c, _, _ in planned_codes({"expert": 0, "novice": 100})][-1] == "N100"
    with pytest.raises(ValueError, match="distinct initials"):
        planned_codes({"expert": 1, "expat": 1})
    assert np.array_equal(williams_design(2), [[0, 1], [1, 0]])
