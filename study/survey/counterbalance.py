"""Counterbalancing: which video order and which statement order each respondent gets.

Model is a within-subjects factor: every respondent watches every video. The
video orders are the rows of a Williams design (a balanced Latin square), dealt
out in turn within each knowledge group, so that with two videos AB and BA come
equally often in every group. Statement order is shuffled per respondent and
video from the stage seed and the respondent's code, so it is reproducible and
recorded, never taken from call order.
"""

from __future__ import annotations

import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from study.seeds import make_rng


def williams_design(k: int) -> np.ndarray:
    """The rows of a Williams design for ``k`` conditions.

    Every condition appears equally often in every position and every ordered
    pair of conditions is adjacent equally often (first-order carry-over
    balance). For even ``k`` one Latin square of ``k`` rows suffices; for odd
    ``k`` the square is followed by its mirrored rows (``2k`` rows).

    Parameters
    ----------
    k : int
        Number of conditions, at least 2.

    Returns
    -------
    numpy.ndarray
        ``(rows, k)`` int array of condition indices; row ``r`` is the order of
        the ``r``-th sequence.

    Examples
    --------
    >>> williams_design(2).tolist()
    [[0, 1], [1, 0]]
    >>> williams_design(4).tolist()
    [[0, 1, 3, 2], [1, 2, 0, 3], [2, 3, 1, 0], [3, 0, 2, 1]]
    >>> len(williams_design(3))
    6
    """
    if k < 2:
        raise ValueError(f"a Williams design needs at least 2 conditions, got {k}")
    # First row 0, 1, k-1, 2, k-2, ...: its successive differences are all distinct mod k.
    first = [0]
    low, high = 1, k - 1
    for position in range(1, k):
        if position % 2:
            first.append(low)
            low += 1
        else:
            first.append(high)
            high -= 1
    square = (np.asarray(first)[None, :] + np.arange(k)[:, None]) % k
    if k % 2:
        square = np.vstack([square, square[:, ::-1]])
    return square.astype(int)


def sequence_label(order: Sequence[int]) -> str:
    """Letters for a video order: conditions 0, 1, 2 are A, B, C (``[1, 0]`` -> ``"BA"``)."""
    return "".join(string.ascii_uppercase[i] for i in order)


@dataclass(frozen=True)
class Assignment:
    """What one respondent sees: the video order and the statement order per video.

    Attributes
    ----------
    code : str
        The respondent code (anonymous).
    group : str
        The knowledge group the assignment was balanced in.
    slot : int
        Index of the respondent within the group; row ``slot % rows`` of the design.
    sequence : str
        The video order as letters, A being the first configured condition.
    conditions : tuple of str
        The condition of the video at each position (position 1 first).
    permutations : tuple of tuple of str
        The item ids in the order shown, per video position.
    """

    code: str
    group: str
    slot: int
    sequence: str
    conditions: tuple[str, ...]
    permutations: tuple[tuple[str, ...], ...]


def assign(
    code: str,
    group: str,
    slot: int,
    conditions: Sequence[str],
    item_ids: Sequence[str],
    seed: int,
    row: int | None = None,
) -> Assignment:
    """The counterbalanced assignment of the ``slot``-th respondent of ``group``.

    Parameters
    ----------
    code : str
        Respondent code; with ``seed`` it alone decides the statement orders.
    group : str
        Knowledge group (the design rows are dealt out per group).
    slot : int
        0-based index of the respondent within the group.
    conditions : sequence of str
        The video conditions in protocol order (A, B, ...).
    item_ids : sequence of str
        The statements in canonical order.
    seed : int
        The survey stage seed.
    row : int, optional
        The design row to give (default ``slot % rows``, the planned deal);
        web respondents get the least-filled row of their group instead.

    Examples
    --------
    >>> a = assign("E01", "expert", 0, ["screen", "vr"], ["s1", "s2", "s3"], seed=7)
    >>> a.sequence, a.conditions
    ('AB', ('screen', 'vr'))
    >>> assign("E02", "expert", 1, ["screen", "vr"], ["s1"], seed=7).sequence
    'BA'
    """
    design = williams_design(len(conditions))
    order = design[(slot if row is None else row) % len(design)]
    permutations = tuple(
        tuple(item_ids[i] for i in make_rng(seed, "statements", code, position).permutation(len(item_ids)))
        for position in range(1, len(conditions) + 1)
    )
    return Assignment(
        code=code,
        group=group,
        slot=slot,
        sequence=sequence_label(order),
        conditions=tuple(conditions[i] for i in order),
        permutations=permutations,
    )


def sequence_labels(k: int) -> list[str]:
    """The sequence labels of the design rows for ``k`` conditions, in row order (``["AB", "BA"]``)."""
    return [sequence_label(order) for order in williams_design(k)]


def least_filled(labels: Sequence[str], filled: Mapping[str, int], dealt: Mapping[str, int]) -> int:
    """The design row to give next: the fewest ``filled``, then the fewest ever ``dealt``, then the first.

    ``filled`` counts the respondents who hold a row now (completed, or active
    within the timeout); ``dealt`` every assignment ever made, so that a tie
    alternates the rows instead of always giving the first.

    Examples
    --------
    >>> least_filled(["AB", "BA"], {"AB": 1, "BA": 1}, {"AB": 3, "BA": 1})
    1
    >>> least_filled(["AB", "BA"], {"AB": 2, "BA": 3}, {})
    0
    """
    return min(range(len(labels)), key=lambda i: (filled.get(labels[i], 0), dealt.get(labels[i], 0), i))


def planned_codes(counts: Mapping[str, int]) -> list[tuple[str, str, int]]:
    """Respondent codes for planned (paper or simulated) respondents: ``(code, group, slot)``.

    A code is the group's initial and a number: ``E01`` .. ``E12``, ``N01`` .. ``N24``.

    Examples
    --------
    >>> planned_codes({"expert": 2, "novice": 1})
    [('E01', 'expert', 0), ('E02', 'expert', 1), ('N01', 'novice', 0)]
    """
    initials = [group[:1].upper() for group in counts]
    if len(set(initials)) != len(initials):
        raise ValueError(f"groups need distinct initials for their codes: {', '.join(counts)}")
    codes = []
    for group, count in counts.items():
        width = max(2, len(str(count)))
        codes += [(f"{group[:1].upper()}{i + 1:0{width}d}", group, i) for i in range(count)]
    return codes


def plan_assignments(
    counts: Mapping[str, int], conditions: Sequence[str], item_ids: Sequence[str], seed: int
) -> list[Assignment]:
    """The assignments of every planned respondent (the forms' manifest).

    Examples
    --------
    >>> plan = plan_assignments({"expert": 12, "novice": 24}, ["screen", "vr"], ["s1", "s2"], seed=1)
    >>> sum(a.sequence == "AB" for a in plan), sum(a.sequence == "BA" for a in plan)
    (18, 18)
    """
    return [assign(code, group, slot, conditions, item_ids, seed) for code, group, slot in planned_codes(counts)]
