"""The live gaze loop: person tracks -> features -> predictor -> controller -> head, every frame.

Every frame (at the predictor's rate, ``robot.perception.rate_hz``), the people in the
person-track stream (:mod:`study.robot.tracks`) become the feature matrix in the
predictor's layout (:class:`~study.robot.tracks.SlotTracker`, the simulated Kinect's slot
code); the exported predictor chooses the target; the robot stage's controller
(:class:`~study.robot.controller.TargetSelector` with its hysteresis, then
:class:`~study.robot.controller.HeadTracker` with its speed and acceleration limits, run
at ``controller.control_hz`` within the frame) turns it into head angles; the head gets
them (``ALMotion.setAngles`` on a Nao, :class:`SimHead` on the simulated one). One row per
frame goes to the decision log (:data:`LOG_COLUMNS`).
"""

from __future__ import annotations

import csv
import gc
import json
import logging
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

import numpy as np

from study.errors import StudyError
from study.people.pose import HEAD_CENTER_M, NECK_HEIGHT_M, pose_people
from study.people.track import ENTER, LEAVE, POINT, STAND, WAVE, PeopleTrack
from study.robot.config import ControllerConfig, LiveConfig, PerceptionConfig, RobotConfig
from study.robot.controller import AHEAD, HeadGeometry, HeadTracker, TargetSelector, aim_head
from study.robot.gaze import Predictor, people_in_slots
from study.robot.scenario import spot
from study.robot.scene import HeadLimits, Scene
from study.robot.tracks import FrameSource, SlotTracker, TrackedPerson, TrackFrame
from study.robot.video import OFFSTAGE_M, render_video

if TYPE_CHECKING:
    from study.perception.chain import PerceivedFrame

log = logging.getLogger("study")

LOG_COLUMNS = (
    "frame",
    "time_s",
    "track_t",
    "frame_age_ms",
    "dropped",
    "dropped_age_ms",
    "<slot>_<feature>",
    "p_<target>",
    "predicted",
    "looked_at",
    "looked_slot",
    "commanded_yaw_deg",
    "commanded_pitch_deg",
    "speed_fraction",
    "measured_yaw_deg",
    "measured_pitch_deg",
    "tracking_error_deg",
    "latency_ms",
)
"""The decision log's columns: the loop's clock, the tracker's time stamp, the age of the frame used
and how many older ones were dropped (and the oldest's age), each slot's features
(``person_1_presence``, ...), the predictor's probabilities and top target, the person looked at
after hysteresis (the tracker's id, or ``ahead``) and their slot, the head angles sent and the
``setAngles`` speed fraction, the head angles measured after the command and their distance from
the previous command, and the latency from the tick to the command sent."""

PERCEPTS_JSONL = "percepts.jsonl"
"""Beside the decision log when the loop's frames are perceived (``--perception``): one JSON line per
logged frame, ``{"frame": n, "t": ..., "direction_deg": ..., "people": [...], "perception_ms": ...}``,
on the log's frame numbers: each person's track record with the evidence it was detected from
(:meth:`study.perception.chain.PerceivedFrame.evidence`; ``t`` the sensor frame's time) and the
perception's cost for that frame."""

HEAD_HEIGHT_M = NECK_HEIGHT_M + HEAD_CENTER_M
"""A tracked person's head is assumed at a standing adult's height (the simulated people's)."""


class Head(Protocol):
    """What the loop needs of a head: :class:`study.robot.naoqi.NaoqiHead` or :class:`SimHead`."""

    def set_head(self, angles_rad: np.ndarray, speed_fraction: float) -> None: ...

    def head_angles(self) -> np.ndarray: ...


class SimHead:
    """The simulated Nao's head: ``setAngles`` moves it toward the command at the fraction of its top speed.

    Parameters
    ----------
    limits : HeadLimits
    dt_s : float
        The time one command has (the frame period).
    """

    def __init__(self, limits: HeadLimits, dt_s: float, start_rad=(0.0, 0.0)) -> None:
        self.limits, self.dt_s = limits, dt_s
        self.angle_rad = np.asarray(start_rad, dtype=float).copy()

    def set_head(self, angles_rad: np.ndarray, speed_fraction: float) -> None:
        goal = np.clip(np.asarray(angles_rad, dtype=float), self.limits.lower_rad, self.limits.upper_rad)
        reach = min(max(speed_fraction, 0.01), 1.0) * self.limits.max_velocity_rad_s * self.dt_s
        self.angle_rad = self.angle_rad + np.clip(goal - self.angle_rad, -reach, reach)

    def head_angles(self) -> np.ndarray:
        return self.angle_rad.copy()


@dataclass
class Decision:
    """One frame of the loop: what it saw, chose and sent."""

    features: np.ndarray
    probabilities: np.ndarray
    predicted: int
    looked_slot: int
    looked_id: str
    commanded_rad: np.ndarray
    speed_fraction: float
    slots: list[TrackedPerson | None] = field(repr=False)


@dataclass(frozen=True)
class RecordedFrame:
    """One frame of a session as the simulated Nao's video shows it.

    Attributes
    ----------
    time_s : float
        When the frame arrived, from the session's start.
    slots : list of TrackedPerson or None
        The person in each of the layout's slots (None: empty).
    measured_rad : ndarray, shape (2,)
        The head's yaw and pitch measured after the command.
    looked_slot : int
        The slot looked at, or AHEAD.
    """

    time_s: float
    slots: list[TrackedPerson | None]
    measured_rad: np.ndarray
    looked_slot: int


class GazeLoop:
    """The per-frame decision: features, predictor, target selection, head control.

    Parameters
    ----------
    predictor : Predictor
        Checked against the layout beforehand (:func:`study.robot.predictors.check_predictor_layout`).
    experiment : {"screen", "vr"}
    perception : PerceptionConfig
        The layout's slot angles and the frame rate.
    controller : ControllerConfig
    geometry : HeadGeometry
        Where the head turns and its eye camera (from the Nao model).
    start_rad : sequence of float
        The head's pose when the loop starts.
    """

    def __init__(
        self,
        predictor: Predictor,
        experiment: str,
        perception: PerceptionConfig,
        controller: ControllerConfig,
        geometry: HeadGeometry,
        start_rad=(0.0, 0.0),
    ) -> None:
        self.predictor = predictor
        self.experiment = experiment
        self.rate_hz = float(getattr(perception.rate_hz, experiment))
        self.dt_s = 1.0 / self.rate_hz
        self.slots = SlotTracker.of(perception, experiment)
        n_slots = self.slots.slot_angles.size
        self.target_names = tuple(predictor.target_names)
        # Each slot is one "person" of the selector; the box has none.
        self.selector = TargetSelector(
            people_in_slots(np.arange(n_slots), self.target_names), self.target_names, controller
        )
        self.substeps = max(1, math.ceil(controller.control_hz / self.rate_hz))
        self.head = HeadTracker(self.dt_s / self.substeps, geometry.limits, controller, np.asarray(start_rad, float))
        self.geometry = geometry
        self.limits = geometry.limits
        predictor.reset()

    def step(self, frame: TrackFrame, number: int = 0) -> Decision:
        """Decide one frame: the target and the head angles to send.

        Raises
        ------
        StudyError
            One line: the predictor raised, or gave probabilities that are not finite
            (frame ``number`` of the session).
        """
        features, slots = self.slots.features(frame)
        if self.selector.current is not None:
            # The selector's "people" are slots: it keeps looking at an id the tracker moved to another.
            self.selector.current = self.slots.moved.get(self.selector.current, self.selector.current)
        try:
            predicted, probabilities = self.predictor.step(features)
            probabilities = np.asarray(probabilities, dtype=float).reshape(len(self.target_names))
        except Exception as error:  # any fault of the model ends the session safely, in one line
            text = " ".join(str(error).split())
            raise StudyError(
                f"the {self.experiment} predictor failed at frame {number}: {type(error).__name__}: {text}"
            ) from None
        if not np.isfinite(probabilities).all():
            raise StudyError(
                f"the {self.experiment} predictor gave probabilities that are not finite at frame {number}: "
                f"{np.array2string(probabilities, precision=3, separator=', ')}"
            )
        present = np.array([person is not None for person in slots])
        looked = self.selector.update(probabilities, present, self.dt_s)
        person = None if looked == AHEAD else slots[looked]
        if person is None:
            desired = np.zeros(2)
        else:
            x, y = spot(person.angle_deg, person.distance_m)
            desired = aim_head(self.geometry, np.array([x, y, HEAD_HEIGHT_M]))
        before = self.head.angle_rad.copy()
        for _ in range(self.substeps):
            commanded = self.head.step(desired)
        # setAngles' speed: enough to arrive within the frame, which the controller keeps under its own limit.
        needed = np.abs(commanded - before) / self.dt_s / self.limits.max_velocity_rad_s
        return Decision(
            features=features,
            probabilities=probabilities,
            predicted=int(predicted),
            looked_slot=int(looked),
            looked_id="ahead" if person is None else person.id,
            commanded_rad=commanded,
            speed_fraction=float(min(max(needed.max(), 0.01), 1.0)),
            slots=slots,
        )


SAFE_SPEED = 0.1
"""Fraction of the head's top speed for the move to the safe pose (the pre-flight's start move's)."""


@dataclass
class LiveSummary:
    """What one live session did."""

    frames: int
    seconds: float
    latency_ms: np.ndarray
    late_frames: int
    switches: int
    log_path: Path
    video_path: Path | None = None
    recorded: list[RecordedFrame] = field(default_factory=list, repr=False)
    dropped: int = 0
    age_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tracking_errors: int = 0
    safe_pose: int = 0
    percepts_path: Path | None = None

    def line(self) -> str:
        """One line: frames, rate, latency (p50, p99 and the worst), stale frames dropped, switches, files."""
        latency = self.latency_ms if self.latency_ms.size else np.array([math.nan])
        p50, p99 = np.percentile(latency, [50, 99])
        age = self.age_ms.max() if self.age_ms.size else math.nan
        rate = self.frames / self.seconds if self.seconds > 0 else 0.0
        where = f"log {self.log_path}" + (f", percepts {self.percepts_path}" if self.percepts_path else "")
        where += f", video {self.video_path}" if self.video_path else ""
        faults = f", {self.tracking_errors} tracking errors" if self.tracking_errors else ""
        faults += f", {self.safe_pose} stalls to the safe pose" if self.safe_pose else ""
        return (
            f"{self.frames} frames in {self.seconds:.1f} s ({rate:.1f} fps, {self.late_frames} late), "
            f"latency p50 {p50:.2f} ms p99 {p99:.2f} ms worst {latency.max():.2f} ms, "
            f"{self.dropped} stale frames dropped, frame age worst {age:.1f} ms{faults}, "
            f"{self.switches} target switches; {where}"
        )


@dataclass
class _Watchdog:
    """The track stream's silence: the safe pose after ``timeout_s``, the end after ``grace_s`` more."""

    timeout_s: float
    grace_s: float
    first_frame_s: float
    source: str
    last_s: float
    heard: bool = False
    safe: bool = False
    stalls: int = 0

    def heard_at(self, now_s: float) -> bool:
        """A new frame; True when it ends a stall (the loop goes on)."""
        resumed = self.safe
        self.last_s, self.heard, self.safe = now_s, True, False
        return resumed

    def check(self, now_s: float) -> bool:
        """True when the head should go to the safe pose now; raises when the grace is over."""
        silent = now_s - self.last_s
        limit = self.timeout_s if self.heard else self.first_frame_s
        if silent > limit + self.grace_s:
            what = f"no track frame for {silent:.2f} s" if self.heard else f"no track frame in {silent:.2f} s"
            raise StudyError(
                f"{self.source}: {what} (watchdog {limit:.3g} s, grace {self.grace_s:g} s): "
                f"{'the tracker stalled' if self.heard else 'the tracker never started'}; "
                "the head was sent to its safe pose"
            )
        if silent > limit and not self.safe:
            self.safe = True
            self.stalls += 1
            return True
        return False


def run_loop(
    loop: GazeLoop,
    tracks: FrameSource,
    head: Head,
    log_path: Path,
    realtime: bool = True,
    record: bool = False,
    live: LiveConfig | None = None,
    on_start: Callable[[float], None] | None = None,
) -> LiveSummary:
    """Run the loop until the track stream ends, at the predictor's rate on the newest frame, logging each decision.

    Parameters
    ----------
    loop : GazeLoop
    tracks : FrameSource
        A person-track stream, or a perception source (:mod:`study.robot.perceived`).
    head : Head
    log_path : Path
        The decision log (CSV, written row by row: an interrupted session keeps its rows). When
        the frames are perceived, :data:`PERCEPTS_JSONL` beside it gets each logged frame's percepts.
    realtime : bool
        Keep the frame rate (sleep to each frame's slot); False runs a recording as fast as it
        can, on its own clock (a live stream is always read in real time).
    record : bool
        Keep each frame's people and measured head (for the simulated Nao's video).
    live : LiveConfig, optional
        The watchdog, the safe pose and the tracking error's bound (default: the defaults).
    on_start : callable, optional
        Called with the loop's origin (:func:`time.perf_counter` seconds; the log's ``time_s``
        zero) as it starts: a session recorder puts the log on its clock with it.

    Returns
    -------
    LiveSummary

    Raises
    ------
    StudyError
        One line: the stream was silent past the watchdog and its grace (the head was sent to
        the safe pose first), or the predictor failed.

    Notes
    -----
    At each tick the loop takes the newest frame that arrived since the previous tick and
    drops the older ones (counted, with the age of the frame used in the log). A tick
    without a new frame sends nothing: the head holds. After ``watchdog_frames`` periods
    without one the head goes to the safe pose; if a frame comes within ``grace_s`` the loop
    goes on, else it ends. The objects alive when the session starts are frozen out of the
    garbage collector's reach (:func:`gc.freeze`), see ``_gc_frozen``.
    """
    live = live or LiveConfig()
    names = loop.predictor.feature_names
    slot_names = [f"person_{k + 1}" for k in range(loop.slots.slot_angles.size)]
    header = ["frame", "time_s", "track_t", "frame_age_ms", "dropped", "dropped_age_ms"]
    header += [f"{slot}_{name}" for slot in slot_names for name in names]
    header += [f"p_{target}" for target in loop.target_names]
    header += ["predicted", "looked_at", "looked_slot", "commanded_yaw_deg", "commanded_pitch_deg"]
    header += ["speed_fraction", "measured_yaw_deg", "measured_pitch_deg", "tracking_error_deg", "latency_ms"]
    latencies: list[float] = []
    ages: list[float] = []
    recorded: list[RecordedFrame] = []
    late = switches = frame_number = dropped = errors = tick = 0
    previous = None
    commanded_before: np.ndarray | None = None
    safe_rad = np.radians(np.asarray(live.safe_pose_deg, dtype=float))
    # A live stream (an adapter is one) comes at its own pace: the loop waits for it, never spins.
    realtime = realtime or getattr(tracks, "live", True)
    virtual = not realtime
    log_path.parent.mkdir(parents=True, exist_ok=True)
    percepts = _PerceptsLog(log_path.with_name(PERCEPTS_JSONL))
    with log_path.open("w", newline="", encoding="utf-8") as stream, percepts, _gc_frozen():
        writer = csv.writer(stream)
        writer.writerow(header)
        # The clocks start after the collection (tens of ms), or a recording's first frames would be stale.
        start = time.perf_counter()
        next_tick = start
        if on_start is not None:
            on_start(start)
        watchdog = _Watchdog(live.watchdog_frames * loop.dt_s, live.grace_s, live.first_frame_s, tracks.source, start)
        tracks.start(start, loop.dt_s)
        while True:
            polled = time.perf_counter()
            now = start + tick * loop.dt_s if virtual else polled
            poll = tracks.poll(now)
            frame = poll.frame
            if frame is not None:
                if watchdog.heard_at(now):
                    log.info("robot: %s: the track stream resumed; the loop goes on", tracks.source)
                age = (now - poll.arrived_s) * 1000
                decision = loop.step(frame, frame_number)
                head.set_head(decision.commanded_rad, decision.speed_fraction)
                latency = (time.perf_counter() - polled) * 1000
                measured = head.head_angles()
                # What the head should have reached: the previous frame's command (this one is on its way).
                reference = decision.commanded_rad if commanded_before is None else commanded_before
                error = float(np.degrees(np.abs(measured - reference)).max())
                errors += error > live.max_tracking_error_deg
                commanded_before = decision.commanded_rad
                latencies.append(latency)
                ages.append(age)
                dropped += poll.dropped
                if previous is not None and decision.looked_id != previous:
                    switches += 1
                previous = decision.looked_id
                row = [frame_number, f"{now - start:.4f}", "" if frame.t is None else f"{frame.t:.4f}"]
                row += [f"{age:.2f}", poll.dropped, "" if poll.dropped == 0 else f"{(now - poll.oldest_s) * 1000:.2f}"]
                row += [f"{v:.6g}" for v in decision.features.reshape(-1)]
                row += [f"{v:.6g}" for v in decision.probabilities]
                looked_slot = "" if decision.looked_slot == AHEAD else slot_names[decision.looked_slot]
                row += [loop.target_names[decision.predicted], decision.looked_id, looked_slot]
                row += [f"{v:.4f}" for v in np.degrees(decision.commanded_rad)]
                row += [f"{decision.speed_fraction:.4f}"]
                row += [f"{v:.4f}" for v in np.degrees(measured)]
                row += [f"{error:.4f}", f"{latency:.3f}"]
                writer.writerow(row)
                if tracks.perceived is not None:
                    percepts.write(frame_number, tracks.perceived)
                if record:
                    recorded.append(RecordedFrame(now - start, decision.slots, measured, decision.looked_slot))
                frame_number += 1
            elif poll.ended:
                break
            elif watchdog.check(now):
                log.warning(
                    "robot: %s: no track frame for %.3f s; the head goes to its safe pose, waiting %g s for the stream",
                    tracks.source,
                    now - watchdog.last_s,
                    live.grace_s,
                )
                head.set_head(safe_rad, SAFE_SPEED)
                commanded_before = None
            if poll.ended:
                break
            tick += 1
            if realtime:
                next_tick += loop.dt_s
                wait = next_tick - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                elif wait < -loop.dt_s:
                    # More than a frame behind: skip the ticks missed rather than rush through them, on the
                    # same grid (a recording's frames stay due on ticks, not half-way between them).
                    late += 1
                    next_tick += math.floor(-wait / loop.dt_s) * loop.dt_s
    seconds = time.perf_counter() - start
    summary = LiveSummary(frame_number, seconds, np.array(latencies), late, switches, log_path, recorded=recorded)
    summary.dropped, summary.age_ms, summary.tracking_errors = dropped, np.array(ages), errors
    summary.safe_pose = watchdog.stalls
    summary.percepts_path = percepts.path if percepts.opened else None
    if errors:
        log.warning(
            "robot: %d frames with the measured head more than %g deg from the command",
            errors,
            live.max_tracking_error_deg,
        )
    return summary


class _PerceptsLog:
    """:data:`PERCEPTS_JSONL`, opened at the first perceived frame (a track stream has none), line by line."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.opened = False
        self._stream: TextIO | None = None

    def write(self, frame_number: int, perceived: PerceivedFrame) -> None:
        if self._stream is None:
            self._stream = self.path.open("w", encoding="utf-8")
            self.opened = True
        record = {"frame": frame_number, **perceived.evidence(), "perception_ms": round(perceived.cost_s * 1000, 3)}
        self._stream.write(json.dumps(record, separators=(",", ":")) + "\n")

    def __enter__(self) -> _PerceptsLog:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._stream is not None:
            self._stream.close()


@contextmanager
def _gc_frozen() -> Iterator[None]:
    """Collect once, then move every object of the process out of the collector's reach for the session.

    The young generations are still collected (they hold the frames' garbage, in microseconds);
    an oldest-generation collection no longer walks the millions of objects torch, pandas and
    MuJoCo left, which took one frame 0.1-1 s.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def people_track(
    recorded: list[RecordedFrame], slot_angles_deg: np.ndarray, rate_hz: float, wings_m: float = 6.0
) -> PeopleTrack:
    """The recorded frames' people as a :class:`PeopleTrack` (one column per slot), to pose and render.

    Absent slots stand in the wings (off the sides; :func:`render_session` hides them); waving
    and pointing are shown fully built up, entering and leaving as standing (the stream gives
    no walking path).
    """
    n_t, n_p = len(recorded), len(slot_angles_deg)
    position = np.zeros((n_t, n_p, 2))
    position[:, :, 1] = np.where(np.asarray(slot_angles_deg) >= 0, wings_m, -wings_m)
    in_scene = np.zeros((n_t, n_p), dtype=bool)
    action = np.full((n_t, n_p), STAND, dtype=np.int8)
    talking = np.zeros((n_t, n_p), dtype=bool)
    gesture = np.zeros((n_t, n_p))
    fast = np.zeros((n_t, n_p), dtype=bool)
    for i, frame in enumerate(recorded):
        for k, person in enumerate(frame.slots):
            if person is None:
                continue
            position[i, k] = spot(person.angle_deg, person.distance_m)
            in_scene[i, k] = True
            talking[i, k] = person.talking
            if person.waving or person.pointing:
                action[i, k] = WAVE if person.waving else POINT
                gesture[i, k] = 1.0
            elif person.movement:
                action[i, k] = ENTER if person.movement <= 2 else LEAVE
                fast[i, k] = person.movement in (2, 4)
    zeros = np.zeros((n_t, n_p))
    return PeopleTrack(
        time_s=np.arange(n_t) / rate_hz,
        names=tuple(f"person_{k + 1}" for k in range(n_p)),
        home_angle_deg=np.asarray(slot_angles_deg, dtype=float),
        position_m=position,
        heading_rad=np.arctan2(-position[..., 1], -position[..., 0]),
        in_scene=in_scene,
        action=action,
        fast=fast,
        sideways=np.zeros((n_t, n_p), dtype=bool),
        talking=talking,
        partner=np.full((n_t, n_p), -1, dtype=int),
        gesture=gesture,
        turn=zeros.copy(),
        walk_speed_m_s=zeros.copy(),
        walked_m=zeros.copy(),
    )


def render_session(path: Path, summary: LiveSummary, loop: GazeLoop, config: RobotConfig) -> float:
    """The simulated Nao's video of a session: the tracked people and the measured head, per frame."""
    recorded = summary.recorded
    track = people_track(recorded, loop.slots.slot_angles, loop.rate_hz)
    names = list(track.names)
    scene = Scene(names)
    head = np.array([frame.measured_rad for frame in recorded]).reshape(-1, 2)
    looked = np.array([frame.looked_slot for frame in recorded], dtype=int)
    labels = []
    for k in range(len(names)):
        ids = sorted({person.id for frame in recorded if (person := frame.slots[k]) is not None})
        labels.append(f"{names[k]} (id {', '.join(ids)})" if ids else names[k])
    poses = pose_people(track)
    # Nobody in a slot: that figure goes out of sight, under the floor (the wings may be in view).
    poses.root_pos_m[~track.in_scene] = OFFSTAGE_M
    video_config = config.model_copy(update={"fps": max(1, round(loop.rate_hz))})
    return render_video(path, scene, poses, head, looked, track.time_s, video_config, labels=labels)


__all__ = [
    "LOG_COLUMNS",
    "PERCEPTS_JSONL",
    "Decision",
    "GazeLoop",
    "LiveSummary",
    "SimHead",
    "render_session",
    "run_loop",
]
