"""``study robot live`` and ``study robot play``: a trained predictor, or a rendered trajectory, on a Nao.

``live`` runs the gaze loop of :mod:`study.robot.live` on a Nao over NAOqi (or, with
``--robot sim``, on the simulated Nao, writing a video), from a person-track stream
(:mod:`study.robot.tracks`), with the exported predictor of the protocol's train stage.
``play`` replays a trajectory the robot stage wrote (``trajectories/<condition>.json``)
with ``ALMotion.angleInterpolation``. Both run the pre-flight of
:class:`study.robot.naoqi.NaoqiHead` first and undo it on exit.
"""

from __future__ import annotations

import gc
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from study._stream import udp_address
from study.errors import DataError, StudyError
from study.protocol import load_protocol
from study.robot.config import RobotConfig
from study.robot.controller import HeadGeometry
from study.robot.gaze import Predictor
from study.robot.limits import limit_trajectory
from study.robot.live import PERCEPTS_JSONL, GazeLoop, SimHead, render_session, run_loop
from study.robot.naoqi import START_RAD, NaoqiHead, angle_interpolation, read_trajectory, robot_url
from study.robot.perceived import open_perception
from study.robot.predictors import CONDITION_ORDER, check_predictor_layout, exported_conditions
from study.robot.scene import Scene, head_limits, load_nao
from study.robot.session import AudioRecorder, CameraRecorder, SessionClock, start_marker, write_session_files
from study.robot.tracks import FrameSource, TrackSource
from study.runner import stage_config, stage_dir
from study.train.files import load_predictor, predictor_file

log = logging.getLogger("study")

DECISIONS_CSV = "decisions.csv"
"""The decision log of a live session (columns: :data:`study.robot.live.LOG_COLUMNS`)."""

SIM_VIDEO = "live.mp4"
"""The simulated Nao's video of a ``--robot sim`` session."""


def _condition(train: Path, condition: str | None) -> str:
    """The predictor to run: the one asked for, else the first exported (screen, then vr)."""
    if condition is not None:
        if not predictor_file(train, condition).is_file():
            raise DataError(f"{predictor_file(train, condition)}: no exported predictor (run `study run` first)")
        return condition
    found = exported_conditions(train)
    if found:
        return found[0]
    raise DataError(
        f"{predictor_file(train, CONDITION_ORDER[0]).parent}: no exported predictor (run `study run` first)"
    )


@dataclass(frozen=True)
class Feed:
    """Where the loop's frames come from: a person-track stream, or a sensor's perceived (one of the two).

    Attributes
    ----------
    tracks : str, optional
        ``--tracks``: a person-track stream, a file, ``-`` or ``udp://HOST:PORT``.
    perception : str, optional
        ``--perception``: a bodies stream (as ``--tracks``), ``naoqi`` or ``ros4hri``
        (:func:`study.robot.perceived.open_perception`), perceived with ``robot.perception.sensors``.
    audio : str, optional
        The bodies stream's microphone array: a multichannel WAV file or a sounddevice input.
    stdin : text stream, optional
        Standard input, for ``-`` (a test may pass another stream).
    """

    tracks: str | None = None
    perception: str | None = None
    audio: str | None = None
    stdin: TextIO | None = None

    def check(self) -> None:
        """Refuse a feed that names neither or both sources, or a bad UDP address, before anything loads."""
        if (self.tracks is None) == (self.perception is None):
            raise DataError("give one of --tracks (person tracks) or --perception (a sensor's stream), not both")
        if self.audio is not None and self.perception is None:
            raise DataError(f"--audio {self.audio}: the microphone array goes with --perception, not --tracks")
        if self.tracks is not None:
            udp_address(self.tracks, "--tracks")
        else:
            assert self.perception is not None
            udp_address(self.perception, "--perception")

    @property
    def name(self) -> str:
        """The source as the user gave it."""
        return self.tracks if self.tracks is not None else str(self.perception)

    def open(self, config: RobotConfig, robot: str) -> FrameSource:
        """The frame source: the track stream, or the perception source with the protocol's sensors."""
        if self.tracks is not None:
            return TrackSource(self.tracks, stdin=self.stdin)
        assert self.perception is not None
        return open_perception(self.perception, config.perception.sensors, robot, self.audio, self.stdin)


def live(
    protocol_path: Path,
    robot: str,
    feed: Feed,
    out: Path | None = None,
    condition: str | None = None,
    realtime: bool = True,
) -> str:
    """Run the live gaze loop until its frames end; one summary line.

    Parameters
    ----------
    protocol_path : Path
        The protocol whose train stage exported the predictor and whose ``robot`` section
        gives the perception layout and sensors, the controller and (for ``sim``) the video settings.
    robot : str
        ``tcp://HOST:9559`` (a Nao), or ``sim`` (the simulated Nao; writes ``live.mp4``).
    feed : Feed
        The person-track stream, or the sensor's stream to perceive.
    out : Path, optional
        The session folder (default ``<run folder>/live/<UTC time>-<condition>``).
    condition : {"screen", "vr"}, optional
        Which exported predictor (default: the first there is, screen before vr).
    realtime : bool
        Keep the predictor's frame rate (False: as fast as possible, for ``sim`` checks).
    """
    config, condition, predictor, out = _prepare(protocol_path, robot, feed, out, condition, "live")
    geometry = HeadGeometry.from_scene(Scene([]))
    # The stream is opened before the robot is touched: a bad --tracks or --perception moves nothing.
    with feed.open(config, robot) as source:
        loop = GazeLoop(predictor, condition, config.perception, config.controller, geometry)
        out.mkdir(parents=True, exist_ok=True)
        if robot == "sim":
            sim = SimHead(geometry.limits, loop.dt_s)
            summary = run_loop(loop, source, sim, out / DECISIONS_CSV, realtime, True, config.live)
            summary.video_path = out / SIM_VIDEO
            render_session(summary.video_path, summary, loop, config)
        else:
            safe = np.radians(config.live.safe_pose_deg)
            with NaoqiHead(robot, geometry.limits, START_RAD, safe_rad=safe) as head:
                summary = run_loop(loop, source, head, out / DECISIONS_CSV, realtime, live=config.live)
    _warn_slots(loop)
    return f"{condition} predictor on {robot}: {summary.line()}"


def _prepare(
    protocol_path: Path, robot: str, feed: Feed, out: Path | None, condition: str | None, kind: str
) -> tuple[RobotConfig, str, Predictor, Path]:
    """The robot section, the condition, its checked predictor and the session folder, addresses checked first."""
    # Every address is checked before the protocol and the predictor load: one line, nothing moved.
    if robot != "sim":
        robot_url(robot)
    feed.check()
    protocol = load_protocol(protocol_path)
    config = stage_config(protocol, "robot")
    train = stage_dir(protocol, "train")
    condition = _condition(train, condition)
    predictor = load_predictor(train, condition)
    check_predictor_layout(predictor, predictor_file(train, condition), condition, config.perception)
    if out is None:
        out = protocol.run_dir / kind / f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{condition}"
    return config, condition, predictor, Path(out)


def _warn_slots(loop: GazeLoop) -> None:
    if loop.slots.left_out:
        log.warning("robot: %d person-frames left out: more people than the layout's slots", loop.slots.left_out)
    if loop.slots.out_of_range:
        log.warning(
            "robot: %d person-frames not tracked: beyond robot.perception.tracking_range_m or tracking_half_angle_deg",
            loop.slots.out_of_range,
        )


def session(
    protocol_path: Path,
    robot: str,
    feed: Feed,
    out: Path,
    audio: str | None = None,
    camera: str | None = None,
    condition: str | None = None,
) -> str:
    """Run the live loop on a Nao and record it on one clock: the log, audio, camera, the start marker.

    The devices open before the robot is touched (one that does not is refused in one line,
    nothing moved); then the marker (tone, flash), the pre-flight and the loop. However the
    loop ends (the stream's end, the watchdog, Ctrl-C) the files are closed and the folder's
    manifest written (with the source, and ``percepts.jsonl`` among its hashed files when the
    frames were perceived). ``audio`` is the room's recording, ``feed.audio`` the perception's
    microphone array. See :mod:`study.robot.session`.
    """
    if robot == "sim":
        raise DataError("--robot sim: a session records a real Nao; use `study robot live --robot sim`")
    config, condition, predictor, out = _prepare(protocol_path, robot, feed, out, condition, "session")
    geometry = HeadGeometry.from_scene(Scene([]))
    clock = SessionClock()
    recorders: list[AudioRecorder | CameraRecorder] = []
    # The stream and the devices open before anything is written or moved: one that does not is refused.
    with feed.open(config, robot) as source:
        try:
            if audio is not None:
                recorders.append(AudioRecorder(audio, out, clock))
            cam = CameraRecorder(camera, out, clock) if camera is not None else None
        except BaseException:
            for recorder in recorders:
                recorder.close()
            raise
        recorders += [cam] if cam is not None else []
        loop = GazeLoop(predictor, condition, config.perception, config.controller, geometry)
        out.mkdir(parents=True, exist_ok=True)
        marker, ended = None, "the track stream ended"
        # The loop's start collects the garbage of torch, pandas and MuJoCo (0.5-1 s with the interpreter held:
        # the recorders' threads would stall and a device's buffer overflow); done here, before they start, and
        # frozen, that collection finds nothing left to walk.
        gc.collect()
        gc.freeze()
        try:
            for recorder in recorders:
                recorder.start()
            marker = start_marker(clock, cam)
            safe = np.radians(config.live.safe_pose_deg)
            with NaoqiHead(robot, geometry.limits, START_RAD, safe_rad=safe) as head:
                summary = run_loop(
                    loop, source, head, out / DECISIONS_CSV, live=config.live, on_start=clock.loop_started
                )
        except BaseException as error:
            ended = "stopped: " + (" ".join(str(error).split()) or type(error).__name__)
            raise
        finally:
            # Every recorder closes and the manifest is written whatever failed; then the first failure is said.
            gc.unfreeze()
            failed: list[StudyError] = []
            for recorder in recorders:
                try:
                    recorder.close()
                except StudyError as error:
                    failed.append(error)
            info = {"robot": robot, "tracks": feed.tracks, "perception": feed.perception}
            info |= {"perception_audio": feed.audio, "condition": condition, "audio": audio, "camera": camera}
            if (out / PERCEPTS_JSONL).is_file():
                info["percepts"] = PERCEPTS_JSONL  # the decision log's percepts, hashed with the other files
            ended = f"stopped: {failed[0]}" if failed and ended == "the track stream ended" else ended
            write_session_files(out, clock, marker, {**info, "ended": ended})
            if failed:
                raise failed[0]
    _warn_slots(loop)
    return f"{condition} predictor on {robot}: {summary.line()}; session recorded in {out}"


def play(trajectory: Path, robot: str, slow_to_limits: bool = False) -> str:
    """Replay a trajectory of the robot stage on a Nao, after the pre-flight; one summary line.

    Its keys are checked against the head's speed and acceleration limits from the start pose
    (:func:`study.robot.limits.limit_trajectory`) before the robot is touched: beyond them it is
    refused in one line, or with ``slow_to_limits`` played that many times slower.
    """
    robot_url(robot)  # checked before the trajectory is read
    limits = head_limits(load_nao())
    keys = read_trajectory(trajectory, limits)
    times = np.array(keys["timeLists"][0], dtype=float)
    angles = np.array(keys["angleLists"], dtype=float).T.reshape(-1, 2)
    played = limit_trajectory(str(trajectory), times, angles, np.array(START_RAD), limits, slow_to_limits)
    slower = ""
    if times.size and played[-1] > times[-1]:
        keys = angle_interpolation(played, angles, limits)
        slower = f", slowed {played[-1] / times[-1]:.2f} times to the head's limits"
    duration = keys["timeLists"][0][-1] if keys["timeLists"][0] else 0.0
    start = time.perf_counter()
    with NaoqiHead(robot, limits, START_RAD) as head:
        head.play(keys)
    seconds = time.perf_counter() - start
    return (
        f"{trajectory}: {len(keys['timeLists'][0])} keys over {duration:.1f} s{slower} played on {robot} "
        f"in {seconds:.1f} s"
    )


def calibrate(protocol_path: Path, image: Path, tag_size_m: float, intrinsics: str, tag_pose: str, **tag) -> str:
    """The sensor's pose on the robot from an image of a tag on its torso (:mod:`study.perception.calibration`).

    ``tag`` takes ``tag_id`` and ``dictionary``. Returns the pose block to paste, after a line
    saying what it came from and what the protocol has now.
    """
    from study.perception.calibration import Intrinsics, calibrate, parse_pose

    now = load_protocol(protocol_path).robot.perception.sensors.pose
    found = calibrate(image, Intrinsics.parse(intrinsics), tag_size_m, parse_pose(tag_pose), **tag)
    return (
        f"# {image}: the colour camera {found.distance_m:.2f} m from the tag, its corners reprojected within "
        f"{found.reprojection_px:.2f} px; {protocol_path} has position_m {list(now.position_m)}, "
        f"yaw {now.yaw_deg:g}, pitch {now.pitch_deg:g}, roll {now.roll_deg:g}\n{found.yaml()}"
    )


__all__ = ["DECISIONS_CSV", "SIM_VIDEO", "calibrate", "live", "play", "session"]
