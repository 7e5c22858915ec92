"""The files the robot stage publishes, their paths, and their loaders.

The survey reads the blinded videos through :func:`read_blinding`:
``blinding.json`` maps each blinded file name (``videos/video_<hex>.mp4``) to
its condition (``"screen"``, ``"vr"`` or the baseline's ``"awareness"``). Respondents only ever see 'Video 1',
'Video 2'; the mapping stays in the run folder and in the response database.
The stage itself writes every file through the names and path functions below. With
``robot.films`` the videos are filmed sessions instead of renders (:mod:`study.robot.films`):
blinded the same way, read the same way, and ``films.json`` (:func:`read_films`) says where
each came from; the simulation's files are then not written.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

from study.context import Published
from study.errors import DataError
from study.seeds import make_rng

BLINDING = "blinding.json"
VIDEOS = "videos"
TRAJECTORIES = "trajectories"
TARGETS = "targets"
PERCEPTION = "perception"
SCENE_CSV = "scene.csv"
ACCURACY = f"{PERCEPTION}/accuracy.json"
FILMS = "films.json"

Row = TypeVar("Row")

FOLDERS = (VIDEOS, TRAJECTORIES, TARGETS, PERCEPTION)
"""The stage's subfolders, made before anything is written."""

_RENDERED = "rendered videos only: "

PUBLISHES = (
    Published(f"{VIDEOS}/video_<hex>.mp4", "one blinded evaluation video per condition, rendered or filmed"),
    Published(BLINDING, "blinded video file name -> condition"),
    Published(
        f"{TRAJECTORIES}/<condition>.json",
        _RENDERED + "the head's NAOqi ALMotion.angleInterpolation arguments",
        optional=True,
    ),
    Published(
        f"{TARGETS}/<condition>.csv",
        _RENDERED + "per frame: the predicted target, the one looked at, head yaw and pitch",
        optional=True,
    ),
    Published(
        f"{PERCEPTION}/<condition>.npy",
        _RENDERED + "the simulated Kinect's feature matrix the predictor saw",
        optional=True,
    ),
    Published(SCENE_CSV, _RENDERED + "per frame and person: position and what the sensor tracked", optional=True),
    Published(
        FILMS,
        "robot.films only: per condition, the filmed session's source file, SHA-256, codec and length, what was "
        "done to it (copied, remuxed, re-encoded, cut at the start marker) and the served file's streams",
        optional=True,
    ),
    Published(
        ACCURACY,
        "robot.perception.source simulated only: per condition, perceived against true features and the target "
        "agreement",
        optional=True,
    ),
)


@dataclass(frozen=True)
class FeatureScore:
    """Perceived against true for one feature (or one code of a coded feature) over slot-frames."""

    feature: str
    true_frames: int
    perceived_frames: int
    true_positive: int
    precision: float
    recall: float
    f1: float


@dataclass(frozen=True)
class PerceptionAccuracy:
    """One condition's perceived features against its true ones."""

    condition: str
    steps: int
    target_agreement: float
    features: tuple[FeatureScore, ...]


def video_file(robot_dir: Path, name: str) -> Path:
    """Where the blinded video ``name`` (``video_<hex>.mp4``) is."""
    return Path(robot_dir) / VIDEOS / name


def trajectory_file(robot_dir: Path, condition: str) -> Path:
    """Where the NAOqi head trajectory of ``condition`` is."""
    return Path(robot_dir) / TRAJECTORIES / f"{condition}.json"


def targets_file(robot_dir: Path, condition: str) -> Path:
    """Where the per-frame targets and head angles of ``condition`` are."""
    return Path(robot_dir) / TARGETS / f"{condition}.csv"


def perception_file(robot_dir: Path, condition: str) -> Path:
    """Where the feature matrices the predictor of ``condition`` saw are."""
    return Path(robot_dir) / PERCEPTION / f"{condition}.npy"


def blinded_names(seed: int, conditions: Sequence[str]) -> dict[str, str]:
    """A distinct video file name per condition, ``video_<8 hex digits>.mp4``, drawn from the stage seed."""
    names: dict[str, str] = {}
    for condition in conditions:
        attempt = 0
        while True:
            token = make_rng(seed, "blinding", condition, attempt).bytes(4).hex()
            name = f"video_{token}.mp4"
            if name not in names.values():
                break
            attempt += 1
        names[condition] = name
    return names


def write_blinding(robot_dir: Path, names: dict[str, str]) -> Path:
    """Write ``blinding.json`` from condition -> blinded video file name; returns its path.

    The file maps the other way, name -> condition, as :func:`read_blinding` reads it;
    keys are sorted so that the same names always give the same bytes.
    """
    path = Path(robot_dir) / BLINDING
    blinding = {name: condition for condition, name in names.items()}
    path.write_text(json.dumps(blinding, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


@dataclass(frozen=True)
class Video:
    """One blinded video: its condition, its blinded name and its file."""

    condition: str
    name: str
    path: Path


def read_blinding(robot_dir: Path | None, conditions: Sequence[str]) -> dict[str, Video] | None:
    """The video of each condition, from the robot stage folder.

    Parameters
    ----------
    robot_dir : Path or None
        The robot stage's output folder.
    conditions : sequence of str
        The conditions the survey shows (``survey.conditions``).

    Returns
    -------
    dict of str to Video, or None
        Condition -> video, or None when the folder has no ``blinding.json``
        (the robot stage has not rendered videos yet).

    Raises
    ------
    DataError
        If ``blinding.json`` is malformed, lacks a condition, has two videos for
        one, or names a video file that does not exist.
    """
    if robot_dir is None:
        return None
    path = Path(robot_dir) / BLINDING
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: not valid JSON: {error}") from None
    if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
        raise DataError(f"{path}: expected a mapping of blinded video file name -> condition")
    videos: dict[str, Video] = {}
    for name, condition in data.items():
        if condition not in conditions:
            continue  # rendered, but not part of this survey
        if condition in videos:
            raise DataError(f"{path}: two videos for condition {condition!r}: {videos[condition].name!r} and {name!r}")
        file = _find_video(Path(robot_dir), name)
        if file is None:
            raise DataError(f"{path}: video {name!r} ({condition}) not found under {Path(robot_dir) / VIDEOS}")
        videos[condition] = Video(condition, file.name, file)
    missing = [c for c in conditions if c not in videos]
    if missing:
        raise DataError(f"{path}: no video for condition {missing[0]!r} (has: {', '.join(sorted(set(data.values())))})")
    return videos


def _find_video(robot_dir: Path, name: str) -> Path | None:
    for candidate in (video_file(robot_dir, name), robot_dir / name, video_file(robot_dir, f"{name}.mp4")):
        if candidate.is_file() and candidate.resolve().is_relative_to(robot_dir.resolve()):
            return candidate
    return None


@dataclass(frozen=True)
class Film:
    """One filmed session imported as a condition's video: where it came from and what the survey serves."""

    condition: str
    name: str
    """The blinded file name under ``videos/``."""
    source: str
    """The source file's name (not its folder)."""
    source_sha256: str
    source_codec: str
    source_audio_codec: str | None
    source_duration_s: float
    action: str
    """``copied``, ``remuxed``, ``re-encoded`` or ``cut at the start marker and re-encoded``."""
    reasons: tuple[str, ...]
    """Why the source could not be served as it was (empty when copied)."""
    trimmed_from_s: float | None
    """Where the cut was made in the source (the end of its start marker), None when not cut."""
    duration_s: float
    fps: float
    width_px: int
    height_px: int
    video_codec: str
    audio_codec: str | None


def write_films(robot_dir: Path, films: Sequence[Film]) -> Path:
    """Write ``films.json``: condition -> the :class:`Film` record of its filmed session."""
    path = Path(robot_dir) / FILMS
    data = {film.condition: {k: v for k, v in asdict(film).items() if k != "condition"} for film in films}
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def read_films(robot_dir: Path) -> list[Film] | None:
    """The filmed session of each condition, or None when the videos were rendered (no ``films.json``).

    Raises
    ------
    DataError
        If ``films.json`` is not the table :func:`write_films` writes.
    """
    return _read_table(Path(robot_dir) / FILMS, "a table of filmed sessions", _film)


def _film(condition: str, entry: dict[str, Any]) -> Film:
    return Film(condition=condition, **{**entry, "reasons": tuple(entry["reasons"])})


def _read_table(path: Path, what: str, record: Callable[[str, Any], Row]) -> list[Row] | None:
    """``record(condition, entry)`` of each entry of the JSON mapping ``path``, or None where there is no file.

    Raises
    ------
    DataError
        One line: the file is not valid JSON, or an entry is not what ``record`` reads (``what`` says what it is).
    """
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return [record(condition, entry) for condition, entry in data.items()]
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError, KeyError, TypeError, ValueError) as error:
        raise DataError(f"{path}: not {what} ({type(error).__name__}: {error})") from None


def write_accuracy(robot_dir: Path, accuracies: Sequence[PerceptionAccuracy]) -> Path:
    """Write ``perception/accuracy.json``: condition -> steps, target agreement and per feature scores.

    Undefined ratios (no true or no perceived frames) are written as null.
    """
    path = Path(robot_dir) / ACCURACY
    data = {
        a.condition: {
            "steps": a.steps,
            "target_agreement": a.target_agreement,
            "features": [{k: _finite(v) for k, v in asdict(f).items()} for f in a.features],
        }
        for a in accuracies
    }
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path


def read_accuracy(robot_dir: Path) -> list[PerceptionAccuracy] | None:
    """The perceived-against-true table of each condition, or None when the stage used oracle perception.

    Raises
    ------
    DataError
        If ``perception/accuracy.json`` is not the table :func:`write_accuracy` writes.
    """
    return _read_table(Path(robot_dir) / ACCURACY, "a perception accuracy table", _accuracy)


def _accuracy(condition: str, entry: dict[str, Any]) -> PerceptionAccuracy:
    features = tuple(_feature_score(row) for row in entry["features"])
    return PerceptionAccuracy(condition, int(entry["steps"]), float(entry["target_agreement"]), features)


def _feature_score(row: dict) -> FeatureScore:
    def ratio(key: str) -> float:
        return math.nan if row[key] is None else float(row[key])

    counts = (int(row["true_frames"]), int(row["perceived_frames"]), int(row["true_positive"]))
    return FeatureScore(str(row["feature"]), *counts, ratio("precision"), ratio("recall"), ratio("f1"))


def _finite(value: object) -> object:
    return None if isinstance(value, float) and math.isnan(value) else value
