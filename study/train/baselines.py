"""Baselines evaluated on the networks' folds (paper section 5).

* :class:`MultiplicativeAttention`: Mashaghi et al.'s attention equation
  ``EA = (prod w_i) P(r) Theta(theta)`` (paper eq. 1), its parameters fitted by
  an evolutionary optimiser (scipy's differential_evolution; they used a
  genetic algorithm and report 51.3 % on the screen data).
* :class:`AdditiveAttention`: Aliasghari et al.'s ``EA = (sum w_k) P(r) O(theta)``
  (eq. 2) over talking, waving, entering and leaving (47.2 % on the screen
  data with their own coefficients, which the paper does not list, so they
  are fitted here the same way).
* :class:`MajorityClass`: always the training set's most frequent target.
* :class:`NearestPerson`: the closest present person.

Each looks only at the last frame of a window (what is happening now) and
scores every target; the target with the highest score is the answer, the
next ones are the second and third detection attempts.

Notes
-----
The functional forms of ``P`` and ``Theta``/``O`` are not given in the paper;
both equations use ``P(r) = exp(-alpha r)`` with ``r`` in metres and
``Theta(theta) = exp(-beta |theta| / 90 deg)``, whose signs and sizes are
fitted. An absent person gets no attention. The screen's box has no cues of
its own: its attention is one fitted constant. In the additive equation a
present person with no cue would have zero attention and could never be
chosen; a fitted ``present`` weight (which may come out near zero) gives such
a person a floor so that proxemics and orientation still rank them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from study.errors import DataError
from study.train.metrics import top_k_accuracy

_LOG_W = (-3.0, 3.0)  # bounds of a log cue weight: a factor between 1/20 and 20
_DECAY = (-3.0, 3.0)  # bounds of alpha (per metre) and beta (per 90 degrees)


@dataclass(frozen=True)
class Scene:
    """The last frame of each window, split into what the baselines read.

    Attributes
    ----------
    present : ndarray of bool, shape (n, n_persons)
    distance_m, angle_deg : ndarray of float, shape (n, n_persons)
    cues : dict of str to ndarray (n, n_persons)
        Social cues as numbers (0/1, or a count for ``pointed_at_by``).
    n_classes : int
        Targets: the persons, then any non-person target (the screen's box).
    """

    present: np.ndarray
    distance_m: np.ndarray
    angle_deg: np.ndarray
    cues: dict[str, np.ndarray]
    n_classes: int

    @property
    def n_persons(self) -> int:
        return int(self.present.shape[1])


def scene_from_frames(
    last_frames: np.ndarray, feature_names: tuple[str, ...], n_persons: int, n_classes: int, source: str = "dataset"
) -> Scene:
    """Read presence, distance, angle and the social cues out of last frames (person-major).

    Understands the screen features (``waving``, ``pointing``, ``talking``,
    ``movement`` 0-4) and the VR features (``characteristic`` 1-8, ``talking``,
    ``pointed_at_by``) of :mod:`study.schedule.model`.

    Raises
    ------
    DataError
        If a feature the baselines need is missing.
    """
    names = list(feature_names)
    for needed in ("presence", "distance_m", "angle_deg"):
        if needed not in names:
            raise DataError(f"{source}: the baselines need the per-person feature {needed!r}, got {names}")
    frames = np.asarray(last_frames, dtype=np.float64).reshape(len(last_frames), n_persons, len(names))

    def column(name: str) -> np.ndarray:
        return frames[:, :, names.index(name)]

    cues: dict[str, np.ndarray] = {}
    for name in ("talking", "waving", "pointing"):
        if name in names:
            cues[name] = (column(name) > 0.5).astype(np.float64)
    if "movement" in names:
        movement = np.rint(column("movement"))
        for code, name in ((1, "entering_slow"), (2, "entering_fast"), (3, "leaving_slow"), (4, "leaving_fast")):
            cues[name] = (movement == code).astype(np.float64)
    if "characteristic" in names:
        characteristic = np.rint(column("characteristic"))
        for code, name in (
            (2, "moving_sideways"),
            (3, "moving_forward"),
            (4, "waving"),
            (5, "crossed_arms"),
            (6, "conversation"),
            (7, "entering_or_leaving"),
            (8, "pointing"),
        ):
            cues[name] = (characteristic == code).astype(np.float64)
    if "pointed_at_by" in names:
        cues["pointed_at_by"] = np.clip(column("pointed_at_by"), 0, None)
    present = column("presence") > 0.5
    if not cues:
        raise DataError(f"{source}: no social cue among the features {names}")
    return Scene(present, column("distance_m"), column("angle_deg"), cues, n_classes)


def _group_rows(scene_key: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge windows whose last frames are equal (the baselines cannot tell them apart)."""
    _, first, inverse = np.unique(scene_key, axis=0, return_index=True, return_inverse=True)
    merged = np.zeros((len(first), counts.shape[1]), dtype=np.float64)
    np.add.at(merged, inverse.ravel(), counts)
    return first, merged


class _Baseline:
    name = "baseline"

    def fit(self, scene: Scene, counts: np.ndarray, rng: np.random.Generator) -> _Baseline:
        return self

    def scores(self, scene: Scene) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class MajorityClass(_Baseline):
    """Always answer the training set's most frequent targets, in order of frequency."""

    name = "majority"

    def fit(self, scene: Scene, counts: np.ndarray, rng: np.random.Generator) -> MajorityClass:
        self.frequency_ = np.asarray(counts, dtype=np.float64).sum(axis=0)
        return self

    def scores(self, scene: Scene) -> np.ndarray:
        return np.broadcast_to(self.frequency_, (len(scene.present), scene.n_classes)).copy()


class NearestPerson(_Baseline):
    """The closest present person; equal distances go to the more central one (smaller |angle|).

    Non-person targets (the box) rank after every present person and before
    absent ones.
    """

    name = "nearest"

    def scores(self, scene: Scene) -> np.ndarray:
        out = np.full((len(scene.present), scene.n_classes), -1e9)
        closeness = -scene.distance_m - 1e-4 * np.abs(scene.angle_deg)
        out[:, : scene.n_persons] = np.where(scene.present, closeness, -np.inf)
        return out


class _AttentionEquation(_Baseline):
    """An attention equation whose parameters differential_evolution fits to training top-1 accuracy."""

    cue_names: tuple[str, ...] = ()

    def __init__(self, generations: int = 100, population: int = 15) -> None:
        self.generations = generations
        self.population = population

    def _cue_matrix(self, scene: Scene) -> np.ndarray:
        raise NotImplementedError

    def _bounds(self, n_cues: int, n_other: int) -> list[tuple[float, float]]:
        raise NotImplementedError

    def _log_attention(self, params: np.ndarray, cues: np.ndarray, scene: Scene) -> np.ndarray:
        raise NotImplementedError

    def _all_scores(self, params: np.ndarray, cues: np.ndarray, scene: Scene) -> np.ndarray:
        """Log-attention of every target, for a batch of parameter vectors: (S, n, n_classes)."""
        n_other = scene.n_classes - scene.n_persons
        persons = self._log_attention(params, cues, scene)  # (S, n, persons)
        persons = np.where(scene.present[None], persons, -np.inf)
        if n_other == 0:
            return persons
        other = np.broadcast_to(params[:, -n_other:][:, None, :], persons.shape[:2] + (n_other,))
        return np.concatenate([persons, other], axis=2)

    def fit(self, scene: Scene, counts: np.ndarray, rng: np.random.Generator) -> _AttentionEquation:
        cues = self._cue_matrix(scene)
        key = np.concatenate([scene.present, scene.distance_m, scene.angle_deg, cues.reshape(len(cues), -1)], axis=1)
        first, merged = _group_rows(key, np.asarray(counts))
        sub = Scene(
            scene.present[first],
            scene.distance_m[first],
            scene.angle_deg[first],
            {k: v[first] for k, v in scene.cues.items()},
            scene.n_classes,
        )
        sub_cues = cues[first]
        total = merged.sum()
        n_other = scene.n_classes - scene.n_persons

        def negative_accuracy(params: np.ndarray) -> np.ndarray:
            params = np.atleast_2d(params.T)  # (S, n_params)
            answer = self._all_scores(params, sub_cues, sub).argmax(axis=2)  # (S, rows)
            hits = np.take_along_axis(merged[None], answer[..., None], axis=2)[..., 0].sum(axis=1)
            return -hits / total

        bounds = self._bounds(cues.shape[2], n_other)
        result = differential_evolution(
            negative_accuracy,
            bounds,
            maxiter=self.generations,
            popsize=self.population,
            polish=False,
            vectorized=True,
            updating="deferred",
            rng=rng,
        )
        self.params_ = result.x
        self.training_accuracy_ = -float(result.fun)
        return self

    def scores(self, scene: Scene) -> np.ndarray:
        return self._all_scores(self.params_[None], self._cue_matrix(scene), scene)[0]


class MultiplicativeAttention(_AttentionEquation):
    """Mashaghi et al.: ``EA = (prod_i w_i) P(r) Theta(theta)`` over every cue a person shows (paper eq. 1).

    ``log EA = sum_i c_i log w_i - alpha r - beta |theta| / 90`` with ``c_i`` the
    cue's value (1 when shown, or how many people point at the person), so a
    cue not shown contributes a factor 1. Parameters: one log weight per cue,
    ``alpha``, ``beta``, and a log attention constant per non-person target.
    """

    name = "mashaghi"

    def _cue_matrix(self, scene: Scene) -> np.ndarray:
        self.cue_names = tuple(sorted(scene.cues))
        return np.stack([scene.cues[name] for name in self.cue_names], axis=2)

    def _bounds(self, n_cues: int, n_other: int) -> list[tuple[float, float]]:
        return [_LOG_W] * n_cues + [_DECAY, _DECAY] + [(-6.0, 6.0)] * n_other

    def _log_attention(self, params: np.ndarray, cues: np.ndarray, scene: Scene) -> np.ndarray:
        n_cues = cues.shape[2]
        log_w = params[:, :n_cues]
        alpha, beta = params[:, n_cues], params[:, n_cues + 1]
        return (
            np.einsum("npc,sc->snp", cues, log_w)
            - alpha[:, None, None] * scene.distance_m[None]
            - beta[:, None, None] * np.abs(scene.angle_deg)[None] / 90.0
        )


class AdditiveAttention(_AttentionEquation):
    """Aliasghari et al.: ``EA = (sum_k w_k) P(r) O(theta)`` over talking, waving, entering and leaving (eq. 2).

    The sum runs over the cues a person shows; ``present`` is a floor weight
    every present person has (see the module notes). Weights lie in [0, 10],
    the box's attention in [0, 20].
    """

    name = "aliasghari"
    _GROUPS = {
        "talking": ("talking",),
        "waving": ("waving",),
        "entering": ("entering_slow", "entering_fast", "entering_or_leaving"),
        "leaving": ("leaving_slow", "leaving_fast"),
    }

    def _cue_matrix(self, scene: Scene) -> np.ndarray:
        columns, names = [scene.present.astype(np.float64)], ["present"]
        for name, members in self._GROUPS.items():
            found = [scene.cues[m] for m in members if m in scene.cues]
            if found:
                columns.append(np.clip(np.sum(found, axis=0), 0, 1))
                names.append(name)
        self.cue_names = tuple(names)
        return np.stack(columns, axis=2)

    def _bounds(self, n_cues: int, n_other: int) -> list[tuple[float, float]]:
        return [(1e-3, 10.0)] + [(0.0, 10.0)] * (n_cues - 1) + [_DECAY, _DECAY] + [(1e-3, 20.0)] * n_other

    def _log_attention(self, params: np.ndarray, cues: np.ndarray, scene: Scene) -> np.ndarray:
        n_cues = cues.shape[2]
        weight_sum = np.einsum("npc,sc->snp", cues, params[:, :n_cues])
        alpha, beta = params[:, n_cues], params[:, n_cues + 1]
        with np.errstate(divide="ignore"):
            return (
                np.log(weight_sum)
                - alpha[:, None, None] * scene.distance_m[None]
                - beta[:, None, None] * np.abs(scene.angle_deg)[None] / 90.0
            )

    def _all_scores(self, params: np.ndarray, cues: np.ndarray, scene: Scene) -> np.ndarray:
        out = super()._all_scores(params, cues, scene)
        n_other = scene.n_classes - scene.n_persons
        if n_other:
            out[..., scene.n_persons :] = np.log(out[..., scene.n_persons :])
        return out


def make_baseline(name: str, generations: int = 100, population: int = 15) -> _Baseline:
    """A fresh baseline by its protocol name (``models.baselines``)."""
    if name == "mashaghi":
        return MultiplicativeAttention(generations, population)
    if name == "aliasghari":
        return AdditiveAttention(generations, population)
    if name == "majority":
        return MajorityClass()
    if name == "nearest":
        return NearestPerson()
    raise ValueError(f"unknown baseline {name!r}")


def evaluate_baseline(
    baseline: _Baseline,
    train: Scene,
    train_counts: np.ndarray,
    test: Scene,
    test_counts: np.ndarray,
    rng: np.random.Generator,
    ks=(1, 2, 3),
) -> dict[str, dict[int, float]]:
    """Fit on one fold's training windows and report top-k accuracy on its training and test windows."""
    baseline.fit(train, train_counts, rng)
    return {
        "train": {k: top_k_accuracy(baseline.scores(train), train_counts, k) for k in ks},
        "test": {k: top_k_accuracy(baseline.scores(test), test_counts, k) for k in ks},
    }
