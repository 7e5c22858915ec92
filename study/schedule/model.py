"""The :class:`Schedule`: a stimulus timeline as tensors and tables.

This is the contract between the schedule stage and every stage after it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import TypeAdapter

from study._records import load_json_record, record_json

SCREEN_FEATURES = ("presence", "distance_m", "waving", "pointing", "talking", "angle_deg", "movement")
"""Per-person features of the screen experiment, in the paper's order (section 3.1.3.1).

``movement``: 0 standing, 1 entering slowly, 2 entering fast, 3 leaving slowly, 4 leaving fast.
"""

VR_FEATURES = ("presence", "distance_m", "characteristic", "talking", "pointed_at_by", "angle_deg")
"""Per-person features of the VR experiment, in the paper's order (section 3.1.3.2).

``characteristic``: 1 standing, 2 moving left or right, 3 moving forward, 4 waving,
5 crossed arms, 6 conversation, 7 entering or exiting, 8 pointing at a person.
``pointed_at_by``: how many people point at this person.
"""

SCREEN_TARGETS = ("person_1", "person_2", "person_3", "person_4", "box")
VR_TARGETS = ("person_1", "person_2", "person_3")

META_JSON = "meta.json"


@dataclass(frozen=True)
class ScheduleMeta:
    """An experiment's ``meta.json``: what a schedule is, without its tensors and tables.

    :meth:`Schedule.save` writes it (:meth:`to_json`), :meth:`load` reads it back as the same
    record; the report and the train stage read it without loading the feature tensor.
    """

    experiment: str
    """``"screen"`` or ``"vr"``."""
    rate_hz: float
    """Frames (screen) or time steps (VR) per second."""
    n_frames: int
    """Frames (screen) or time steps (VR)."""
    feature_names: tuple[str, ...]
    """The per-person features, in the tensor's order (:data:`SCREEN_FEATURES`, :data:`VR_FEATURES`)."""
    target_names: tuple[str, ...]
    """The classification labels: the people (and the box, screen only)."""

    def to_json(self) -> str:
        """The record as ``meta.json``'s text: an indented JSON mapping, the fields in order."""
        return record_json(self)

    @classmethod
    def load(cls, folder: Path) -> ScheduleMeta:
        """An experiment folder's ``meta.json``, read back as the record :meth:`Schedule.save` wrote.

        Raises
        ------
        DataError
            If the file is missing, is not JSON or does not hold the record: one line naming the file,
            the first bad key and how to write it again.

        Examples
        --------
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> meta = ScheduleMeta("vr", 25.0, 3, VR_FEATURES, VR_TARGETS)
        >>> _ = (folder / META_JSON).write_text(meta.to_json())
        >>> ScheduleMeta.load(folder) == meta
        True
        """
        return load_json_record(Path(folder) / META_JSON, _META, _REWRITE)


_META = TypeAdapter(ScheduleMeta)
"""Validates ``meta.json`` as the record; strict: no ``"25"`` for 25.0."""
_REWRITE = "the schedule stage writes it: rerun it (study run PROTOCOL --force schedule)"


@dataclass(frozen=True)
class Schedule:
    """A stimulus timeline.

    Attributes
    ----------
    experiment : str
        ``"screen"`` or ``"vr"``.
    rate_hz : float
        Frames (screen) or time steps (VR) per second: 24 or 25.
    features : ndarray of float32, shape (n_frames, n_persons, n_features)
        The network inputs per frame: 4 x 7 (screen) or 3 x 6 (VR), feature
        order as in :data:`SCREEN_FEATURES` or :data:`VR_FEATURES`. An absent
        person has all features 0 except the angle of their slot.
    feature_names : tuple of str
    target_names : tuple of str
        The classification labels: the people (and the box, screen only).
    situation : ndarray of int32, shape (n_frames,)
        The social situation (scenario) id of each frame, from 0.
    positions : DataFrame
        One row per frame and target: ``frame``, ``time_s``, ``target``,
        ``present`` (bool), ``angle_deg``, ``distance_m``, and for the screen
        experiment the on-screen box of the target on the
        ``frame_width_px`` x ``frame_height_px`` frame: ``x_min_px``,
        ``y_min_px``, ``x_max_px``, ``y_max_px`` (origin top left).
    events : DataFrame
        One row per situation: ``situation_id``, ``start_s``, ``end_s``, then
        for each person ``person_<k>_activity`` and ``person_<k>_speech``
        (the voice line, empty when silent). Further columns: ``people``
        (how many stand in the situation); screen: per person ``distance``
        (``near``/``far``, empty when not on screen), ``waving``,
        ``pointing``, ``talking`` (0/1) and ``movement`` (``enters_slow``,
        ``enters_fast``, ``leaves_slow``, ``leaves_fast`` or empty); VR:
        ``permutation_id`` (the standing permutation, 0-19 in the order of
        :func:`study.schedule.vr.standing_permutations`) and per person
        ``distance``, ``talking`` (0/1), ``pointing_at`` (a target name or
        empty) and ``transition`` (``enters``, ``exits``, ``steps_forward``,
        ``steps_back`` or empty).
    """

    experiment: str
    rate_hz: float
    features: np.ndarray
    feature_names: tuple[str, ...]
    target_names: tuple[str, ...]
    situation: np.ndarray
    positions: pd.DataFrame
    events: pd.DataFrame

    @property
    def n_frames(self) -> int:
        return int(self.features.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """Onset of each frame in seconds."""
        return np.arange(self.n_frames) / self.rate_hz

    @property
    def meta(self) -> ScheduleMeta:
        """What ``meta.json`` records of this schedule."""
        return ScheduleMeta(
            self.experiment, self.rate_hz, self.n_frames, tuple(self.feature_names), tuple(self.target_names)
        )

    def save(self, folder: Path) -> None:
        """Write ``features.npy``, ``situation.npy``, ``positions.csv``, ``events.csv`` and ``meta.json``."""
        folder.mkdir(parents=True, exist_ok=True)
        np.save(folder / "features.npy", np.ascontiguousarray(self.features, dtype=np.float32))
        np.save(folder / "situation.npy", np.ascontiguousarray(self.situation, dtype=np.int32))
        self.positions.to_csv(folder / "positions.csv", index=False, float_format="%.6g")
        self.events.to_csv(folder / "events.csv", index=False, float_format="%.6g")
        (folder / META_JSON).write_text(self.meta.to_json())

    @classmethod
    def load(cls, folder: Path) -> Schedule:
        """Read a schedule written by :meth:`save`."""
        meta = ScheduleMeta.load(folder)
        return cls(
            experiment=meta.experiment,
            rate_hz=meta.rate_hz,
            features=np.load(folder / "features.npy"),
            feature_names=meta.feature_names,
            target_names=meta.target_names,
            situation=np.load(folder / "situation.npy"),
            positions=pd.read_csv(folder / "positions.csv"),
            events=pd.read_csv(folder / "events.csv", keep_default_na=False),
        )


def load_schedules(folder: Path) -> dict[str, Schedule]:
    """Every experiment's schedule in a schedule stage folder, by experiment name."""
    return {sub.name: Schedule.load(sub) for sub in sorted(folder.iterdir()) if (sub / META_JSON).is_file()}
