"""The VR experiment's stimulus: the 3D animation of paper section 3.1.2.

Up to three people stand at -45, 0 and 45 degrees, each near or far. A
*standing permutation* says who stands where: 12 with two people (which two
of the three places, each near or far) and 8 with three (each near or far).
Each permutation is shown for ``situations_per_permutation`` (6) situations
of ``situation_s`` (5 s); the 20 permutations are shown in a random order.

How the situations are filled
-----------------------------
The paper's six kinds of activity fill the six situations of a permutation:
standing, waving, crossed arms, conversation with another person, pointing at
another person, and a move (left or right by ``move_offset_deg``, or forward by
``move_forward_m``, and back). Over the whole clip every person does each of
the six equally often (with the paper's numbers: 16 times each in the 96
situations each person is in); a conversation always involves two people
together; standing, waving, crossed arms and pointing are silent half the
times and spoken half the times (with the paper's voice lines,
:data:`VOICE_LINES`); a conversation is always spoken (the first speaker tells
of the exam, the other replies); moves are silent. Who is pointed at and who
speaks first are spread evenly too.

When a permutation gives way to the next, the people who leave walk out, the
people who come walk in from ``enter_angle_deg`` (outside the headset's field
of view) and those who stay but change between near and far step forward or
back, all in the first ``walk_s`` of the new permutation's first situation
(characteristic 7 for entering and exiting, 3 for stepping); their activity
in that situation starts when they arrive. Every move follows a minimum-jerk
ramp.
"""

from __future__ import annotations

from collections import Counter
from itertools import combinations, combinations_with_replacement

import numpy as np
import pandas as pd

from study.schedule._balance import balanced_flags, balanced_labels
from study.schedule._motion import excursion, ramp
from study.schedule.config import VRScheduleConfig
from study.schedule.model import VR_FEATURES, VR_TARGETS, Schedule

N_PERSONS = 3

VOICE_LINES = {
    "standing": "I am so happy to be with you",
    "waving": "Hey, look at me over here",
    "crossed_arms": "I am so bored; no one pays attention to me",
    "pointing": "Hey, look at him, look at him",
    "conversation_first": "I had a math exam today, and it was very difficult",
    "conversation_reply": "You have studied a lot for that. I hope you get a good score",
}
"""The voice lines of paper section 3.1.2, by activity (a conversation has two)."""

CHARACTERISTIC_CODES = {
    "standing": 1,
    "moving_left": 2,
    "moving_right": 2,
    "moving_forward": 3,
    "waving": 4,
    "crossed_arms": 5,
    "conversation": 6,
    "entering_exiting": 7,
    "pointing": 8,
}
"""The paper's characteristic codes (feature ``characteristic``); 0 when absent."""

ACTIVITY_KINDS = ("standing", "waving", "crossed_arms", "conversation", "pointing", "moving")
"""The six kinds of activity of a standing permutation's six situations."""

_SPOKEN_OR_SILENT = ("standing", "waving", "crossed_arms", "pointing")
_PAIRS = ((0, 1), (0, 2), (1, 2))
_DISTANCE_PATTERNS = (("near", "near"), ("near", "far"), ("far", "near"), ("far", "far"))
_THREE_PATTERNS = (
    ("near", "far", "near"),
    ("far", "near", "far"),
    ("near", "near", "far"),
    ("far", "far", "near"),
    ("far", "near", "near"),
    ("near", "far", "far"),
    ("near", "near", "near"),
    ("far", "far", "far"),
)


Standing = tuple[str | None, str | None, str | None]
"""Where each of the three places has someone standing: ``"near"``, ``"far"`` or None (nobody)."""


def standing_permutations() -> list[Standing]:
    """The 20 standing permutations in canonical order: per place ``"near"``, ``"far"`` or None.

    Two-person and three-person permutations alternate for the first 16 (so a
    demo that takes the first few gets both kinds, and every place), the
    remaining four two-person ones follow. The two-person ones cycle through
    the three pairs of places.

    Examples
    --------
    >>> perms = standing_permutations()
    >>> len(perms), sum(p.count(None) == 1 for p in perms), sum(None not in p for p in perms)
    (20, 12, 8)
    >>> perms[0], perms[1]
    (('near', 'near', None), ('near', 'far', 'near'))
    """
    twos: list[Standing] = []
    for i in range(12):
        pair = _PAIRS[i % 3]
        pattern = _DISTANCE_PATTERNS[(i // 3 + i % 3) % 4]
        places: list[str | None] = [None] * N_PERSONS
        for place, distance in zip(pair, pattern):
            places[place] = distance
        twos.append((places[0], places[1], places[2]))
    threes: list[Standing] = list(_THREE_PATTERNS)
    order: list[Standing] = []
    for i in range(8):
        order += [twos[i], threes[i]]
    return order + twos[8:]


def build_vr_schedule(config: VRScheduleConfig, rng: np.random.Generator) -> Schedule:
    """Lay out the 3D animation's situations and sample them every ``step_s``.

    Parameters
    ----------
    config : VRScheduleConfig
        Its ``experiments.vr.schedule`` section of the protocol (the paper's permutations by default).
    rng : numpy.random.Generator
        Draws every random choice of the layout (``make_rng(ctx.seed, "vr")``).

    Returns
    -------
    Schedule
        ``features`` of shape (steps, 3, 6) in :data:`VR_FEATURES` order, the
        situation of each step, per-step positions, and one events row per
        situation with each person's activity, voice line, distance, talking,
        whom they point at and how they enter, leave or step.

    Examples
    --------
    >>> from study.seeds import make_rng
    >>> schedule = build_vr_schedule(VRScheduleConfig(permutations=2), make_rng(0, "vr"))
    >>> schedule.features.shape
    (1500, 3, 6)
    """
    canonical = standing_permutations()[: config.n_permutations]
    order = rng.permutation(len(canonical))
    arrangement = [canonical[i] for i in order]
    n_per = config.situations_per_permutation
    situations = [(q, i) for q in range(len(arrangement)) for i in range(n_per)]
    present = np.array([[place is not None for place in arrangement[q]] for q, _ in situations])
    plan = _plan_activities(present, n_per, rng)
    steps = round(config.situation_s / config.step_s)
    features, transitions = _render(config, arrangement, present, plan, steps, rng)
    situation = np.repeat(np.arange(len(situations), dtype=np.int32), steps)
    events = _events_table(config, arrangement, order, present, plan, transitions, steps)
    return Schedule(
        experiment="vr",
        rate_hz=1.0 / config.step_s,
        features=features,
        feature_names=VR_FEATURES,
        target_names=VR_TARGETS,
        situation=situation,
        positions=_positions_table(config, features),
        events=events,
    )


# ------------------------------------------------------------------ who does what


def _plan_activities(present: np.ndarray, n_per: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Per situation and person: activity name, whether spoken, whom pointed at, conversation role.

    Returns arrays of shape (situations, 3): ``activity`` (object: an
    :data:`ACTIVITY_KINDS` name with moves resolved to ``moving_left``,
    ``moving_right`` or ``moving_forward``; "" when absent), ``spoken``
    (bool), ``target`` (int, the person pointed at, -1 if none) and ``first``
    (bool, who opens a conversation).
    """
    n_situations = len(present)
    activity = _fill_other_activities(present, n_per, rng, _plan_conversations(present, n_per, rng))

    # Moves: forward or sideways, sideways left or right, half each per person.
    situation, person = np.nonzero(activity == "moving")
    forward = balanced_flags([1] * len(person), person, rng)
    left = balanced_flags([1] * len(person), list(zip(person, forward)), rng)
    for s, p, to_front, to_left in zip(situation, person, forward, left):
        activity[s, p] = "moving_forward" if to_front else ("moving_left" if to_left else "moving_right")

    spoken = np.zeros((n_situations, N_PERSONS), dtype=bool)
    situation, person = np.nonzero(np.isin(activity, _SPOKEN_OR_SILENT))
    kinds = activity[situation, person]
    spoken[situation, person] = balanced_flags([1] * len(person), list(zip(person, kinds)), rng, strata=kinds)
    spoken[activity == "conversation"] = True

    first = np.zeros((n_situations, N_PERSONS), dtype=bool)
    opened = np.zeros(N_PERSONS, dtype=np.int64)
    for s in rng.permutation(n_situations):
        talkers = np.flatnonzero(activity[s] == "conversation")
        if len(talkers):
            key = np.lexsort((rng.random(2), opened[talkers]))
            first[s, talkers[key[0]]] = True
            opened[talkers[key[0]]] += 1

    target = np.full((n_situations, N_PERSONS), -1, dtype=np.int64)
    pointed = np.zeros(N_PERSONS, dtype=np.int64)
    situation, person = np.nonzero(activity == "pointing")
    # Two pointers beside a third person both point at him (as in the paper's figure 1-b), so
    # that pointed_at_by reaches 2; every other pointer points at whoever has been pointed at least.
    pointers = Counter(situation.tolist())
    for index in range(len(person)):
        s, p = situation[index], person[index]
        if pointers[s] == 2 and present[s].sum() == 3:
            third = int(np.flatnonzero(present[s] & (activity[s] != "pointing"))[0])
            target[s, p] = third
            pointed[third] += 1
    # Forced choices (two people present) first, so the free ones can even out the counts.
    options = present[situation].sum(axis=1)
    for index in np.lexsort((rng.random(len(person)), options)):
        s, p = situation[index], person[index]
        if target[s, p] >= 0:
            continue
        others = np.flatnonzero(present[s] & (np.arange(N_PERSONS) != p))
        key = np.lexsort((rng.random(len(others)), pointed[others]))
        target[s, p] = others[key[0]]
        pointed[others[key[0]]] += 1
    return {"activity": activity, "spoken": spoken, "target": target, "first": first}


def _plan_conversations(present: np.ndarray, n_per: int, rng: np.random.Generator) -> np.ndarray:
    """(situations, people) activities: ``"conversation"`` so that each person converses in a sixth of their situations.

    Conversations pair two people of a permutation in one situation. For each
    permutation (in a random order) the choice of pairs that keeps every
    person's count closest to a sixth of the situations seen so far wins;
    several random orders are tried and the first that ends exactly balanced
    (or else the closest) is kept. Everything else is ``""``.
    """
    activity = np.full((len(present), N_PERSONS), "", dtype=object)
    n_perm = len(present) // n_per
    people = [tuple(np.flatnonzero(present[q * n_per])) for q in range(n_perm)]
    total = present.sum(axis=0) / len(ACTIVITY_KINDS)
    best: dict[int, tuple[tuple[int, int], ...]] = {}
    best_error = np.inf
    for _attempt in range(50):
        count = np.zeros(N_PERSONS)
        seen = np.zeros(N_PERSONS)
        chosen: dict[int, tuple[tuple[int, int], ...]] = {}
        for q in rng.permutation(n_perm):
            seen[list(people[q])] += n_per
            pairs = list(combinations(people[q], 2))
            options: list[tuple[tuple[int, int], ...]] = [()]
            for size in range(1, min(3, n_per) + 1):
                options += list(combinations_with_replacement(pairs, size))
            scores = []
            for option in options:
                gain = np.zeros(N_PERSONS)
                for a, b in option:
                    gain[a] += 1
                    gain[b] += 1
                if gain.max(initial=0) > n_per:
                    scores.append(np.inf)
                    continue
                scores.append(float(np.sum((count + gain - seen / len(ACTIVITY_KINDS)) ** 2)))
            score = np.asarray(scores)
            winners = np.flatnonzero(score == score.min())
            option = options[int(winners[rng.integers(len(winners))])]
            chosen[int(q)] = option
            for a, b in option:
                count[a] += 1
                count[b] += 1
        error = float(np.abs(count - total).max())
        if error < best_error:
            best, best_error = chosen, error
        if error < 1:
            break
    for q, option in best.items():
        situations = q * n_per + rng.choice(n_per, size=len(option), replace=False)
        for s, (a, b) in zip(situations, option):
            activity[s, a] = activity[s, b] = "conversation"
    return activity


def _fill_other_activities(
    present: np.ndarray, n_per: int, rng: np.random.Generator, conversations: np.ndarray
) -> np.ndarray:
    """``conversations`` with every remaining present (situation, person) given one of the five other kinds, evenly.

    Each person's counts are equal over the clip (one more for some kinds when
    the free situations do not divide by five, chosen so that the six kinds
    stay as even as possible); within a permutation a person repeats a kind
    only when they have more free situations than kinds are left.
    """
    activity = conversations.copy()
    others = [kind for kind in ACTIVITY_KINDS if kind != "conversation"]
    n_perm = len(present) // n_per
    for person in range(N_PERSONS):
        free = present[:, person] & (activity[:, person] == "")
        n_free = int(free.sum())
        if n_free == 0:
            continue
        n_conv = int((activity[:, person] == "conversation").sum())
        # Fill up to the common level of all six kinds first, then spread the rest.
        level = (n_free + n_conv) // len(ACTIVITY_KINDS)
        remaining = {kind: max(0, level) for kind in others}
        spare = n_free - sum(remaining.values())
        while spare < 0:  # more conversations than a sixth: the others share what is left
            kind = max(remaining, key=lambda k: (remaining[k], rng.random()))
            remaining[kind] -= 1
            spare += 1
        for kind in balanced_labels(spare, others, rng):
            remaining[kind] += 1
        for q in range(n_perm):
            slots = np.flatnonzero(free[q * n_per : (q + 1) * n_per]) + q * n_per
            picked: list[str] = []
            for _ in slots:
                fresh = [k for k in others if remaining[k] > 0 and k not in picked]
                pool = fresh or [k for k in others if remaining[k] > 0]
                most = max(remaining[k] for k in pool)
                top = [k for k in pool if remaining[k] == most]
                kind = top[int(rng.integers(len(top)))]
                remaining[kind] -= 1
                picked.append(kind)
            for s, kind in zip(slots, rng.permutation(np.asarray(picked, dtype=object))):
                activity[s, person] = kind
    return activity


# ------------------------------------------------------------------ steps


def _render(
    config: VRScheduleConfig,
    arrangement: list[tuple[str | None, ...]],
    present: np.ndarray,
    plan: dict[str, np.ndarray],
    steps: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, dict[tuple[int, int], str]]:
    n_situations = len(present)
    n_per = config.situations_per_permutation
    total = n_situations * steps
    slots = np.asarray(config.person_angles_deg, dtype=np.float64)
    feature = {name: np.zeros((total, N_PERSONS), dtype=np.float64) for name in VR_FEATURES}
    feature["angle_deg"][:] = slots
    walk = max(1, min(round(config.walk_s / config.step_s), steps // 2))
    distance_m = {"near": config.near_m, "far": config.far_m}
    transitions: dict[tuple[int, int], str] = {}

    def side(person: int) -> float:
        if slots[person] != 0:
            return float(np.sign(slots[person]))
        return 1.0 if rng.integers(2) else -1.0

    for s in range(n_situations):
        q = s // n_per
        start, stop = s * steps, (s + 1) * steps
        before = arrangement[q - 1] if q > 0 and s % n_per == 0 else arrangement[q]
        for person in range(N_PERSONS):
            now, was = arrangement[q][person], before[person]
            if now is None and was is not None:  # walks out
                transitions[(s, person)] = "exits"
                frames = slice(start, start + walk)
                feature["presence"][frames, person] = 1
                feature["distance_m"][frames, person] = distance_m[was]
                feature["angle_deg"][frames, person] = ramp(
                    slots[person], side(person) * config.enter_angle_deg, walk, include_end=True
                )
                feature["characteristic"][frames, person] = CHARACTERISTIC_CODES["entering_exiting"]
            if now is None:
                continue
            base = distance_m[now]
            feature["presence"][start:stop, person] = 1
            feature["distance_m"][start:stop, person] = base
            begin = start
            if was is None:  # walks in from outside the field of view
                transitions[(s, person)] = "enters"
                feature["angle_deg"][start : start + walk, person] = ramp(
                    side(person) * config.enter_angle_deg, slots[person], walk, include_end=False
                )
                feature["characteristic"][start : start + walk, person] = CHARACTERISTIC_CODES["entering_exiting"]
                begin = start + walk
            elif was != now:  # steps between near and far
                transitions[(s, person)] = "steps_forward" if now == "near" else "steps_back"
                feature["distance_m"][start : start + walk, person] = ramp(
                    distance_m[was], base, walk, include_end=True
                )
                feature["characteristic"][start : start + walk, person] = CHARACTERISTIC_CODES["moving_forward"]
                begin = start + walk
            _act(config, feature, plan, s, person, begin, stop, base, slots[person])
    features = np.stack([feature[name] for name in VR_FEATURES], axis=-1).astype(np.float32)
    return features, transitions


def _act(
    config: VRScheduleConfig,
    feature: dict[str, np.ndarray],
    plan: dict[str, np.ndarray],
    s: int,
    person: int,
    begin: int,
    stop: int,
    base_m: float,
    slot_deg: float,
) -> None:
    """Write one person's activity over steps ``begin:stop`` of situation ``s``."""
    kind = plan["activity"][s, person]
    frames = slice(begin, stop)
    n = stop - begin
    feature["characteristic"][frames, person] = CHARACTERISTIC_CODES[kind]
    if kind == "moving_forward":
        feature["distance_m"][frames, person] = excursion(base_m, -config.move_forward_m, n)
    elif kind in ("moving_left", "moving_right"):
        offset = -config.move_offset_deg if kind == "moving_left" else config.move_offset_deg
        feature["angle_deg"][frames, person] = excursion(slot_deg, offset, n)
    elif kind == "conversation":
        # Turn-taking: the opener talks in the first half, the other replies in the second.
        half = begin + n // 2
        talk = slice(begin, half) if plan["first"][s, person] else slice(half, stop)
        feature["talking"][talk, person] = 1
    elif kind == "pointing":
        feature["pointed_at_by"][frames, plan["target"][s, person]] += 1
    if plan["spoken"][s, person] and kind != "conversation":
        feature["talking"][frames, person] = 1


def _positions_table(config: VRScheduleConfig, features: np.ndarray) -> pd.DataFrame:
    n_steps = features.shape[0]
    index = {name: i for i, name in enumerate(VR_FEATURES)}
    step = np.repeat(np.arange(n_steps), N_PERSONS)
    return pd.DataFrame(
        {
            "frame": step,
            "time_s": step * config.step_s,
            "target": np.tile(np.asarray(VR_TARGETS, dtype=object), n_steps),
            "present": (features[:, :, index["presence"]] > 0).reshape(-1),
            "angle_deg": features[:, :, index["angle_deg"]].astype(np.float64).reshape(-1),
            "distance_m": features[:, :, index["distance_m"]].astype(np.float64).reshape(-1),
        }
    )


# ------------------------------------------------------------------ events


def _events_table(
    config: VRScheduleConfig,
    arrangement: list[tuple[str | None, ...]],
    order: np.ndarray,
    present: np.ndarray,
    plan: dict[str, np.ndarray],
    transitions: dict[tuple[int, int], str],
    steps: int,
) -> pd.DataFrame:
    n_per = config.situations_per_permutation
    rows = []
    for s in range(len(present)):
        q = s // n_per
        row: dict[str, object] = {
            "situation_id": s,
            "start_s": round(s * steps * config.step_s, 9),
            "end_s": round((s + 1) * steps * config.step_s, 9),
            "permutation_id": int(order[q]),
            "people": int(present[s].sum()),
        }
        for person in range(N_PERSONS):
            prefix = f"person_{person + 1}_"
            kind = plan["activity"][s, person]
            speech = ""
            if kind == "conversation":
                speech = VOICE_LINES["conversation_first" if plan["first"][s, person] else "conversation_reply"]
            elif plan["spoken"][s, person]:
                speech = VOICE_LINES[kind]
            target = plan["target"][s, person]
            row[prefix + "activity"] = kind or "absent"
            row[prefix + "speech"] = speech
            row[prefix + "distance"] = arrangement[q][person] or ""
            row[prefix + "talking"] = int(bool(speech))
            row[prefix + "pointing_at"] = VR_TARGETS[target] if target >= 0 else ""
            row[prefix + "transition"] = transitions.get((s, person), "")
        rows.append(row)
    return pd.DataFrame(rows)
