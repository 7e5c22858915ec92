"""The participants stage: simulated or recorded recordings -> raw files, labels and QC."""

from __future__ import annotations

import datetime as _dt
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.context import StageContext
from study.errors import DataError
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.participants.asc import write_asc
from study.participants.attention import simulate_looks
from study.participants.config import (
    ExperimentParticipants,
    ParticipantsConfig,
    ScreenParticipantsConfig,
    VRParticipantsConfig,
)
from study.participants.files import GAZE, LABELS, PARTICIPANT_COLUMNS, PARTICIPANTS, QC
from study.participants.ingestion import ingest_screen, ingest_vr
from study.participants.labelling import oracle_ceiling
from study.participants.metadata import draw_group
from study.participants.qc import exclusion, qc_table
from study.participants.simulate_screen import simulate_eye_recording
from study.participants.simulate_vr import simulate_head_recording, write_headset_csv
from study.participants.targets import imported_tracks
from study.schedule.model import Schedule, load_schedules
from study.schedule.targets import TargetTracks
from study.seeds import make_rng
from study.stimuli.files import load_aois


def simulate_participant(
    schedule: Schedule,
    tracks: TargetTracks,
    config: ScreenParticipantsConfig | VRParticipantsConfig,
    rng: np.random.Generator,
    path: Path,
    participant_id: str,
    *,
    date: str = "Mon May  1 09:00:00 2023",
) -> Path:
    """Simulate one participant watching the stimulus and write their raw device file.

    Parameters
    ----------
    schedule, tracks
        The stimulus and its targets' positions.
    config : ScreenParticipantsConfig or VRParticipantsConfig
        The experiment's participants section (its ``simulation`` settings).
    rng : numpy.random.Generator
        The participant's own generator.
    path : Path
        Where to write: an EyeLink ASC file (screen) or a headset CSV (VR).
    participant_id : str
    date : str
        The ASC preamble's recording date.

    Returns
    -------
    Path
        ``path``.
    """
    simulation = config.simulation
    looks = simulate_looks(schedule, tracks, simulation.attention, rng)
    if isinstance(config, ScreenParticipantsConfig):
        recording = simulate_eye_recording(looks, tracks, schedule.rate_hz, simulation, rng)
        write_asc(path, recording, participant_id=participant_id, date=date)
    else:
        write_headset_csv(path, simulate_head_recording(looks, tracks, schedule.rate_hz, simulation, rng))
    return path


def _session_date(seed: int, experiment: str, index: int) -> str:
    # Sessions on consecutive mornings and afternoons from May 2023, minutes drawn per participant.
    minutes = int(make_rng(seed, experiment, "session", index).integers(0, 50))
    day, half = divmod(index, 2)
    when = _dt.datetime(2023, 5, 1, 9 + 5 * half, minutes, 0) + _dt.timedelta(days=day)
    return when.ctime()


def _recorded_files(config: ScreenParticipantsConfig | VRParticipantsConfig) -> list[dict[str, Any]]:
    if config.files:
        return [
            {"id": f.id, "path": f.path, "sex": f.sex or "", "age_y": f.age_y, "onset_s": f.onset_s}
            for f in config.files
        ]
    folder = config.folder
    paths = sorted(p for p in folder.glob(config.pattern) if p.is_file())
    if not paths:
        raise DataError(f"{folder}: no recordings match {config.pattern!r}")
    return [{"id": p.stem, "path": p, "sex": "", "age_y": None, "onset_s": 0.0} for p in paths]


def _run_experiment(name: str, schedule: Schedule, section: ExperimentParticipants, ctx: StageContext) -> str:
    config = section.participants
    # The areas of interest of the clip the participants watched, projected from its rendered geometry.
    tracks = load_aois(ctx.inputs["stimuli"], name, tuple(schedule.target_names))
    if tracks.n_frames != schedule.n_frames:
        raise DataError(
            f"{ctx.inputs['stimuli'] / name}: areas of interest for {tracks.n_frames} frames, the schedule has "
            f"{schedule.n_frames}; rerun the stimuli stage"
        )
    folder = ctx.output / name
    (folder / "raw").mkdir(parents=True)
    if config.source == "simulate":
        people = _simulate_people(name, schedule, tracks, config, folder / "raw", ctx)
    else:
        people = _copy_recordings(config, folder / "raw", ".asc" if schedule.experiment == "screen" else ".csv")
    labels, gaze, rows = _ingest_people(name, people, schedule, tracks, section.ingest, ctx)
    source = "simulated" if config.source == "simulate" else "recorded"
    _write_tables(folder, people, labels, gaze, rows, source)
    analysed = np.array([not row["excluded"] for row in rows], dtype=bool)
    ceiling = oracle_ceiling(labels[analysed], len(schedule.target_names))
    kept = float((labels[analysed] >= 0).mean())
    return (
        f"{name}: {len(people)} {source} participants, {_excluded_words(rows, section.ingest)}"
        f"{kept:.1%} of frames kept, oracle ceiling {ceiling:.1%}"
    )


def _excluded_words(rows: list[dict[str, Any]], ingest_config: ScreenIngestConfig | VRIngestConfig) -> str:
    """``1 excluded (validation 1), 3 analysed, `` -- or nothing when no rule is declared and nobody excluded."""
    rules = [r for r in rows if r["excluded"]]
    declared = any(v not in (None, False) for v in ingest_config.exclude.model_dump().values())
    if not rules and not declared:
        return ""
    counts = pd.Series([r["excluded"] for r in rules], dtype=object).value_counts(sort=False)
    by_rule = f" ({', '.join(f'{rule} {n}' for rule, n in counts.items())})" if len(counts) else ""
    return f"{len(rules)} excluded{by_rule}, {len(rows) - len(rules)} analysed, "


def _simulate_people(
    name: str,
    schedule: Schedule,
    tracks: TargetTracks,
    config: ScreenParticipantsConfig | VRParticipantsConfig,
    raw: Path,
    ctx: StageContext,
) -> list[dict[str, Any]]:
    """Draw the group's metadata and write each simulated participant's device file into ``raw``."""
    suffix = ".asc" if schedule.experiment == "screen" else ".csv"
    group = draw_group(config.count, config.group, make_rng(ctx.seed, name, "group"))
    people = [
        {"id": row.id, "sex": row.sex, "age_y": row.age_y, "onset_s": 0.0, "path": raw / f"{row.id}{suffix}"}
        for row in group.itertuples(index=False)
    ]
    for index, person in enumerate(ctx.progress.track(people, f"{name}: simulating participants")):
        simulate_participant(
            schedule,
            tracks,
            config,
            make_rng(ctx.seed, name, person["id"]),
            person["path"],
            person["id"],
            date=_session_date(ctx.seed, name, index),
        )
    return people


def _copy_recordings(
    config: ScreenParticipantsConfig | VRParticipantsConfig, raw: Path, suffix: str
) -> list[dict[str, Any]]:
    """Copy each recorded file into ``raw`` (named by its participant id) and list the participants."""
    people = []
    for person in _recorded_files(config):
        target = raw / f"{person['id']}{Path(person['path']).suffix or suffix}"
        shutil.copyfile(person["path"], target)
        # Read the user's own file (same bytes as the copy), so that every error names it.
        people.append({**person, "path": target, "source": Path(person["path"])})
    return people


def _ingest_people(
    name: str,
    people: list[dict[str, Any]],
    schedule: Schedule,
    tracks: TargetTracks,
    ingest_config: ScreenIngestConfig | VRIngestConfig,
    ctx: StageContext,
) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """Read every participant's file back through study.ingest: labels and gaze (participants x frames), QC rows.

    Each row carries the declared exclusion that applies (``excluded``, ``exclusion_reason``;
    :func:`study.participants.qc.exclusion`); a participant nobody excluded must keep a frame.
    """
    labels = np.full((len(people), schedule.n_frames), -1, dtype=np.int8)
    gaze = np.full((len(people), schedule.n_frames, 2), np.nan, dtype=np.float32)
    label_tracks = None
    if isinstance(ingest_config, ScreenIngestConfig) and ingest_config.aois is not None:
        label_tracks = imported_tracks(ingest_config.aois, tracks)
    rows = []
    for k, person in enumerate(ctx.progress.track(people, f"{name}: ingesting recordings")):
        path = person.get("source", person["path"])
        if schedule.experiment == "screen":
            labels[k], row, gaze[k] = ingest_screen(
                path, person["id"], schedule, tracks, ingest_config, label_tracks=label_tracks
            )
        else:
            labels[k], row, gaze[k] = ingest_vr(
                path, person["id"], schedule, tracks, ingest_config, onset_s=person["onset_s"]
            )
        row["excluded"], row["exclusion_reason"] = exclusion(row, ingest_config.exclude)
        if row["frames_kept"] == 0 and not row["excluded"]:
            raise DataError(
                f"{path}: no frame looks at any target ({row['frames_no_gaze']} without gaze, "
                f"{row['frames_noise']} on nothing); check the recording and the ingest settings"
            )
        rows.append(row)
    if rows and all(row["excluded"] for row in rows):
        reasons = "; ".join(f"{row['participant']}: {row['exclusion_reason']}" for row in rows)
        raise DataError(f"{name}: the declared exclusions (ingest.exclude) leave no participant to analyse ({reasons})")
    return labels, gaze, rows


def _write_tables(
    folder: Path,
    people: list[dict[str, Any]],
    labels: np.ndarray,
    gaze: np.ndarray,
    rows: list[dict[str, Any]],
    source: str,
) -> None:
    """Write the experiment's labels, gaze, QC table and participants table (study.participants.files)."""
    np.save(folder / LABELS, labels)
    np.save(folder / GAZE, gaze)
    qc_table(rows).to_csv(folder / QC, index=False, float_format="%.6g")
    table = pd.DataFrame(
        {
            "id": [p["id"] for p in people],
            "sex": [p["sex"] for p in people],
            "age_y": [p["age_y"] for p in people],
            "file": [str(Path(p["path"]).relative_to(folder)) for p in people],
            "source": source,
            "onset_s": [p["onset_s"] for p in people],
            "excluded": [row["excluded"] for row in rows],
        },
        columns=list(PARTICIPANT_COLUMNS),
    )
    table.to_csv(folder / PARTICIPANTS, index=False)


def run(config: ParticipantsConfig, ctx: StageContext) -> str:
    """Simulate or copy each experiment's recordings, ingest them, label them and check them.

    Parameters
    ----------
    config : ParticipantsConfig
        Per experiment, its ``participants`` and ``ingest`` sections.
    ctx : StageContext
        Reads ``ctx.inputs["schedule"]`` and the areas of interest of ``ctx.inputs["stimuli"]``
        (labelling and simulated participants look at the rendered figures, not the schedule's boxes).

    Returns
    -------
    str
        One line per experiment joined by ``; ``: participants, those the
        declared exclusions left out (by rule) and those analysed, then over
        the analysed: the share of frames kept and the oracle ceiling (share of
        kept frames on which a participant looks at the frame's majority target).

    Notes
    -----
    Writes per experiment the files :data:`study.participants.files.PUBLISHES` lists.
    """
    schedules = load_schedules(ctx.inputs["schedule"])
    parts = []
    for name, section in config.items():
        if name not in schedules:
            raise DataError(f"{ctx.inputs['schedule']}: no {name} schedule; rerun the schedule stage")
        parts.append(_run_experiment(name, schedules[name], section, ctx))
    return "; ".join(parts)
