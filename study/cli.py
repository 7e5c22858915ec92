"""The ``study`` command line: argument parsing and printing only.

Each sub-command calls one function of :mod:`study.runner` or
:mod:`study.commands` and prints what it returns.

Errors a user can cause print one line on stderr and exit with status 2: the
project's own (:class:`~study.errors.StudyError`), misuse of the command line,
and what the operating system refuses (a folder that is not writable, a full
disk, a name too long: the path and the reason). Ctrl-C at any moment prints
one line and exits with 130. Anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import errno
import logging
import os
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from rich.console import Console
from rich.table import Table

from study import __version__
from study.errors import StudyError

if TYPE_CHECKING:
    from study.protocol import Protocol

# Every handler below imports what it runs when it runs: the protocol and the runner import every
# stage's configuration (a second or more), the commands their own libraries (sqlalchemy, starlette
# and uvicorn for the survey, torch for the models, MuJoCo for the robot). Each command pays only for
# its own, and every import happens inside main()'s guard, so Ctrl-C during one prints one line.

console = Console()
err_console = Console(stderr=True)


def _say(line: str) -> None:
    """One line of a command's result on stdout, as it is: never wrapped at the terminal's width (a path
    broken in two cannot be copied or grepped), never read as rich markup."""
    console.print(line, markup=False, highlight=False, soft_wrap=True)


def _relative(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def cmd_run(args: argparse.Namespace) -> int:
    from study.progress import Progress
    from study.protocol import load_protocol
    from study.runner import run_protocol

    protocol = load_protocol(args.protocol)
    if args.jobs:
        return _print_jobs(protocol)
    if args.scheduler is not None:
        protocol = _with_scheduler(protocol, args.scheduler)
    progress = Progress(quiet=args.quiet, console=err_console)
    reports = run_protocol(protocol, until=args.until, only=args.only, force=args.force, progress=progress)
    table = Table(title=f"study run {protocol.name}")
    table.add_column("stage")
    table.add_column("status")
    table.add_column("seconds", justify="right")
    table.add_column("outputs")
    for report in reports:
        outputs = f"{_relative(report.output)}/ ({report.files} files)"
        if report.summary:
            outputs += f"\n{report.summary}"
        style = "green" if report.status == "ran" else "dim"
        table.add_row(report.stage, f"[{style}]{report.status}[/]", f"{report.seconds:.1f}", outputs)
    console.print(table)
    for report in reports:
        if report.stage == "report":
            _say(f"Report: {_relative(report.output / 'index.html')}")
    return 0


def _with_scheduler(protocol: Protocol, text: str) -> Protocol:
    """The protocol with ``models.engine`` as ``--scheduler`` says (local, slurm, dask or an address)."""
    from study.train.config import engine_from_flag

    try:
        engine = engine_from_flag(text, protocol.models.engine)
    except ValueError as error:
        raise StudyError(str(error)) from None
    models = protocol.models.model_copy(update={"engine": engine})
    return protocol.model_copy(update={"models": models})


def _print_jobs(protocol: Protocol) -> int:
    """``study run PROTOCOL --jobs``: the train stage's jobs, done, running and left."""
    from study.runner import run_in_progress
    from study.train.jobs import JOB_STATES, job_status

    rows = job_status(protocol.run_dir, "train", live=run_in_progress(protocol.run_dir))
    if not rows:
        _say(f"{protocol.name}: no train jobs planned yet in {_relative(protocol.run_dir)}/")
        return 0
    counts = {status: sum(r.status == status for r in rows) for status in JOB_STATES}
    table = Table(title=f"train jobs of {protocol.name}")
    for column in ("job", "key", "status"):
        table.add_column(column)
    style = {"done": "green", "running": "yellow", "left": "dim"}
    for row in rows:
        table.add_row(row.label, row.key, f"[{style[row.status]}]{row.status}[/]")
    console.print(table)
    _say(f"{len(rows)} jobs: {counts['done']} done, {counts['running']} running, {counts['left']} left")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from study.protocol import load_protocol
    from study.train.preflight import check_machine

    for path in args.protocols:
        protocol = load_protocol(path)
        # What the train stage needs of this machine (a GPU, a scheduler): study run checks it first too.
        check_machine(protocol.models, protocol.where)
        _say(f"{path}: ok ({protocol.name}, experiments: {', '.join(n for n, _ in protocol.experiments.items())})")
    return 0


def cmd_models(args: argparse.Namespace) -> int:
    from study.commands.models import print_models
    from study.protocol import load_protocol

    print_models(load_protocol(args.protocol), console)
    return 0


def cmd_power(args: argparse.Namespace) -> int:
    from study.commands.power import print_power, run_power
    from study.progress import Progress

    protocol = _owned(args.protocol, write=True)
    if args.scheduler is not None:
        protocol = _with_scheduler(protocol, args.scheduler)
    with Progress(quiet=args.quiet, console=err_console) as progress:
        done = run_power(protocol, progress=progress, pilot=args.pilot, gaze=_gaze_models(args))
    print_power(done, console)
    _say(f"power analysis written to {_relative(done.folder)}/ in {done.seconds:.1f} s")
    return 0


def _gaze_models(args: argparse.Namespace) -> list[str] | None:
    """``--gaze``'s models: None without it, [] for the defaults, else ``--models``' list."""
    if args.models is not None and not args.gaze:
        raise StudyError("--models applies to --gaze only")
    if not args.gaze:
        return None
    return [name.strip() for name in args.models.split(",")] if args.models else []


def cmd_prereg(args: argparse.Namespace) -> int:
    from study.commands.prereg import build_prereg, open_fields, write_prereg
    from study.protocol import load_protocol

    protocol = load_protocol(args.protocol)
    folder = args.output if args.output is not None else protocol.run_dir / "prereg"
    if args.check:
        written = folder / "prereg.md"
        left = open_fields(folder) if written.is_file() else build_prereg(protocol).open_fields()
        where = _relative(written) if written.is_file() else f"{args.protocol} (not written yet)"
        _say(f"{len(left)} fields left for the researcher in {where}")
        for line in left:
            _say(f"  {line}")
        return 0
    prereg = build_prereg(protocol)
    target = write_prereg(prereg, folder, force=args.force)
    left = prereg.open_fields()
    _say(
        f"preregistration written to {_relative(target)}/ (prereg.md, .html, .pdf, .json); "
        f"{len(left)} fields left for the researcher (study prereg --check)"
    )
    return 0


def _owned(path: Path, *, write: bool) -> Protocol:
    """The protocol at ``path``, once its run folder is its own (not another protocol file's of the same name).

    ``write``: the command writes into the run folder (the web database, the
    default forms), which then records this protocol as its own.
    """
    from study.protocol import load_protocol
    from study.runner import claim_run_dir

    protocol = load_protocol(path)
    claim_run_dir(protocol, write=write)
    return protocol


def _check_port(host: str, port: int) -> None:
    """Refuse a port another program holds, as one line (uvicorn would log it and exit 1)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as error:
        raise StudyError(f"--host {host}: {error.strerror or error}") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as error:
            reason = (error.strerror or str(error)).lower()
            raise StudyError(f"{host}:{port}: {reason}; choose another --port") from None


def cmd_forms(args: argparse.Namespace) -> int:
    from study.commands.survey import write_forms

    folder = write_forms(_owned(args.protocol, write=args.output is None), output=args.output, force=args.force)
    _say(f"forms written to {_relative(folder)}/")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from study.commands.survey import serve

    protocol = _owned(args.protocol, write=True)
    _check_port(args.host, args.port)
    serve(protocol, host=args.host, port=args.port)
    return 0


def cmd_responses_export(args: argparse.Namespace) -> int:
    from study.commands.survey import export_responses

    path = export_responses(_owned(args.protocol, write=False), args.output, force=args.force)
    _say(f"responses exported to {_relative(path)}")
    return 0


def cmd_responses_import(args: argparse.Namespace) -> int:
    from study.commands.survey import import_responses
    from study.runner import claim_run_dir

    # The run folder is recorded as this protocol's only once the import succeeded (all or nothing).
    protocol = _owned(args.protocol, write=False)
    count = import_responses(protocol, args.file)
    claim_run_dir(protocol, write=True)
    _say(f"{count} responses imported from {args.file}")
    return 0


def cmd_responses_withdraw(args: argparse.Namespace) -> int:
    from study.commands.survey import withdraw_respondent
    from study.protocol import load_protocol

    for line in withdraw_respondent(load_protocol(args.protocol), args.code):
        _say(f"withdrawn: {line}")
    return 0


def cmd_responses_forget_panel(args: argparse.Namespace) -> int:
    from study.commands.survey import forget_panel_links
    from study.protocol import load_protocol

    count = forget_panel_links(load_protocol(args.protocol))
    _say(f"{count} panel links deleted; the answers are no longer linked to panel ids")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from study.commands.report import build_reports

    path = build_reports(args.protocols)
    _say(f"report: {_relative(path)}")
    return 0


def cmd_export_bids(args: argparse.Namespace) -> int:
    from study.commands.export import export_bids
    from study.protocol import load_protocol

    _say(export_bids(load_protocol(args.protocol), args.output, force=args.force).summary)
    return 0


def cmd_init(args: argparse.Namespace) -> int:
    from study.commands.init import init_study

    folder = init_study(args.folder, design=args.design)
    _say(
        f"study folder written to {_relative(folder)}/; edit it, then run "
        f"`study validate {_relative(folder / 'protocol.yaml')}`"
    )
    return 0


def cmd_robot_live(args: argparse.Namespace) -> int:
    from study.commands.robot import Feed, live

    feed = Feed(args.tracks, args.perception, args.audio)
    _say(live(args.protocol, args.robot, feed, out=args.out, condition=args.condition))
    return 0


def cmd_robot_perceive(args: argparse.Namespace) -> int:
    from study.commands.perceive import perceive

    _say(perceive(args.protocol, args.bodies, args.out, audio=args.audio, layout=args.layout, evidence=args.evidence))
    return 0


def cmd_robot_session(args: argparse.Namespace) -> int:
    from study.commands.robot import Feed, session

    feed = Feed(args.tracks, args.perception, args.perception_audio)
    _say(session(args.protocol, args.robot, feed, args.out, args.audio, args.camera, condition=args.condition))
    return 0


def cmd_robot_align(args: argparse.Namespace) -> int:
    from study.robot.align import align

    found = align(args.session, args.external, args.out)
    _say(
        f"{args.external}: start marker found by its {found.found_by} at "
        f"{found.tone_at_s if found.found_by == 'tone' else found.flash_at_s:.4f} s; offset to the session clock "
        f"{found.offset_s:+.4f} s; trimmed copy in {args.out}"
    )
    return 0


def cmd_robot_calibrate(args: argparse.Namespace) -> int:
    from study.commands.robot import calibrate

    tag = {"tag_id": args.tag_id, "dictionary": args.dictionary}
    _say(calibrate(args.protocol, args.image, args.tag_size, args.intrinsics, args.tag_pose, **tag))
    return 0


def cmd_robot_play(args: argparse.Namespace) -> int:
    from study.commands.robot import play

    _say(play(args.trajectory, args.robot, slow_to_limits=args.slow_to_limits))
    return 0


_PERCEPTION_HELP = (
    "perceive a sensor's stream with robot.perception.sensors: a bodies stream (a file, - or udp://HOST:PORT), "
    "naoqi[:tcp://HOST:PORT] or ros4hri[:ws://HOST:PORT]"
)
_ARRAY_HELP = "with --perception BODIES: the microphone array, a multichannel WAV (time 0 the bodies') or an input"


def _add_feed(parser: argparse.ArgumentParser, audio_flag: str) -> None:
    """--tracks or --perception (one of them), and the perception's microphone array."""
    feed = parser.add_mutually_exclusive_group(required=True)
    feed.add_argument("--tracks", metavar="SOURCE", help="person tracks: a JSON-lines file, - or udp://HOST:PORT")
    feed.add_argument("--perception", metavar="SOURCE", help=_PERCEPTION_HELP)
    parser.add_argument(audio_flag, metavar="WAV_OR_DEVICE", help=_ARRAY_HELP)


class UsageError(Exception):
    """Misuse of the command line (an unknown option, stage or command), printed as one line."""


class _Parser(argparse.ArgumentParser):
    """argparse, but misuse is one error line (``study run: argument --until: invalid choice ...``), not usage."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see `{self.prog} --help`)")


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be 1 to 65535, got {port}")
    return port


def _output_options(parser: argparse.ArgumentParser, output: str, force: str) -> None:
    """``-o/--output`` (help ``output``) and ``--force`` (help ``force``): where a command writes, and its guard."""
    parser.add_argument("-o", "--output", type=Path, help=output)
    parser.add_argument("--force", action="store_true", help=force)


def _scheduler_option(parser: argparse.ArgumentParser, jobs: str) -> None:
    """``--scheduler WHERE``: where ``jobs`` run, overriding the protocol's ``models.engine``."""
    parser.add_argument(
        "--scheduler",
        metavar="WHERE",
        help=f"where {jobs} run: local (joblib), slurm (models.engine.slurm), dask "
        "(models.engine.address) or a Dask scheduler's address tcp://host:port; overrides models.engine",
    )


def build_parser() -> argparse.ArgumentParser:
    from study.runner import STAGE_ORDER

    parser = _Parser(prog="study", description="Run a gaze study from one YAML protocol.")
    parser.add_argument("--version", action="version", version=f"study {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    init = commands.add_parser("init", help="write a study folder to edit: protocol, questionnaire, analysis plan")
    init.add_argument("folder", type=Path)
    init.add_argument(
        "--design",
        choices=("paper", "demo"),
        default="paper",
        help="start from the paper's full design (default) or the quick demo's",
    )
    init.set_defaults(handler=cmd_init)

    run = commands.add_parser("run", help="run a protocol's stages (skipping those already up to date)")
    run.add_argument("protocol", type=Path)
    run.add_argument("--until", metavar="STAGE", choices=STAGE_ORDER, help="stop after this stage")
    run.add_argument("--only", metavar="STAGE", choices=STAGE_ORDER, help="run this stage alone")
    run.add_argument(
        "--force",
        metavar="STAGE",
        action="append",
        nargs="?",
        const="all",
        default=[],
        choices=(*STAGE_ORDER, "all"),
        help="rerun this stage even if it is up to date (repeatable); alone or `all`: every stage the run "
        "covers, which also takes over a run folder another protocol file of the same name made",
    )
    run.add_argument("--quiet", action="store_true", help="log lines instead of progress bars")
    _scheduler_option(run, "the train stage's jobs")
    run.add_argument(
        "--jobs", action="store_true", help="show the train stage's jobs (done, running, left) and run nothing"
    )
    run.set_defaults(handler=cmd_run)

    validate = commands.add_parser("validate", help="check protocol files without running anything")
    validate.add_argument("protocols", type=Path, nargs="+")
    validate.set_defaults(handler=cmd_validate)

    models = commands.add_parser("models", help="list the configured gaze models with their parameter counts")
    models.add_argument("protocol", type=Path)
    models.set_defaults(handler=cmd_models)

    power = commands.add_parser(
        "power", help="a-priori power and sample size of every planned test (the plan's apriori section)"
    )
    power.add_argument("protocol", type=Path)
    power.add_argument(
        "--pilot",
        type=Path,
        metavar="RUN",
        help="a finished run's folder (runs/<name>): its responses' cell means, SD and correlation per statement "
        "are the assumed effects, not the plan's",
    )
    power.add_argument(
        "--gaze",
        action="store_true",
        help="also the gaze models' power: the fold-to-fold SD of test top-1 and of two models' difference by "
        "simulated participants (the plan's apriori.gaze grid), and the participants a comparison needs",
    )
    power.add_argument(
        "--models",
        metavar="LIST",
        help="with --gaze: the models compared, comma-separated (networks lstm,transformer are trained with the "
        "protocol's settings; default: the parameter-free baselines and the oracle)",
    )
    _scheduler_option(power, "the CLMM's simulated studies (apriori.ordinal) and the gaze models' folds")
    power.add_argument("--quiet", action="store_true", help="log lines instead of progress bars")
    power.set_defaults(handler=cmd_power)

    prereg = commands.add_parser(
        "prereg", help="the preregistration (AsPredicted and OSF) from the protocol, as Markdown and HTML"
    )
    prereg.add_argument("protocol", type=Path)
    _output_options(
        prereg,
        "folder for the documents (default: <runs>/<name>/prereg)",
        "replace the output folder even if `study prereg` did not write it",
    )
    prereg.add_argument(
        "--check", action="store_true", help="list the fields left for the researcher and write nothing"
    )
    prereg.set_defaults(handler=cmd_prereg)

    forms = commands.add_parser("forms", help="write one printable questionnaire form per respondent code")
    forms.add_argument("protocol", type=Path)
    _output_options(
        forms,
        "folder for the forms (default: in the run folder)",
        "replace the output folder even if `study forms` did not write it",
    )
    forms.set_defaults(handler=cmd_forms)

    serve = commands.add_parser("serve", help="serve the survey web app")
    serve.add_argument("protocol", type=Path)
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=_port, default=8000, help="TCP port, 1-65535 (default 8000)")
    serve.set_defaults(handler=cmd_serve)

    responses = commands.add_parser("responses", help="export or import questionnaire responses")
    actions = responses.add_subparsers(dest="action", required=True, metavar="ACTION")
    export = actions.add_parser("export", help="write all stored responses as a long-format CSV")
    export.add_argument("protocol", type=Path)
    _output_options(
        export, "CSV file (default: in the run folder)", "replace the output file even if it is not an earlier export"
    )
    export.set_defaults(handler=cmd_responses_export)
    imported = actions.add_parser("import", help="store responses from another tool's CSV export")
    imported.add_argument("protocol", type=Path)
    imported.add_argument("file", type=Path)
    imported.set_defaults(handler=cmd_responses_import)
    withdraw = actions.add_parser(
        "withdraw", help="delete a respondent everywhere at their request and rerun the survey and analysis"
    )
    withdraw.add_argument("protocol", type=Path)
    withdraw.add_argument("code", help="the respondent code, or the panel's participant id")
    withdraw.set_defaults(handler=cmd_responses_withdraw)
    forget = actions.add_parser("forget-panel", help="delete the panel ids linked to respondents (study closed)")
    forget.add_argument("protocol", type=Path)
    forget.set_defaults(handler=cmd_responses_forget_panel)

    report = commands.add_parser("report", help="build a protocol's HTML report, or a comparison of several")
    report.add_argument("protocols", type=Path, nargs="+")
    report.set_defaults(handler=cmd_report)

    exports = commands.add_parser("export", help="export a run's recordings in a standard layout")
    formats = exports.add_subparsers(dest="format", required=True, metavar="FORMAT")
    bids = formats.add_parser("bids", help="the recordings as a BIDS 1.11 dataset (eye-tracking and motion)")
    bids.add_argument("protocol", type=Path)
    bids.add_argument("output", type=Path, help="a new or empty folder (or an earlier export, replaced)")
    bids.add_argument("--force", action="store_true", help="replace a folder this command did not write")
    bids.set_defaults(handler=cmd_export_bids)

    robot = commands.add_parser("robot", help="a trained predictor or a rendered trajectory on a Nao over NAOqi")
    robot_actions = robot.add_subparsers(dest="action", required=True, metavar="ACTION")
    live = robot_actions.add_parser("live", help="the live gaze loop: person tracks -> predictor -> head, per frame")
    live.add_argument("protocol", type=Path)
    live.add_argument("--robot", required=True, metavar="URL", help="tcp://HOST:9559, or sim for the simulated Nao")
    _add_feed(live, "--audio")
    live.add_argument("--out", type=Path, metavar="DIR", help="session folder (default: <run>/live/<time>-<e>)")
    live.add_argument("--condition", choices=("screen", "vr"), help="which exported predictor (default: the first)")
    live.set_defaults(handler=cmd_robot_live)
    rec = robot_actions.add_parser("session", help="the live loop on a Nao, recorded on one clock with a start marker")
    rec.add_argument("protocol", type=Path)
    rec.add_argument("--robot", required=True, metavar="URL", help="tcp://HOST:9559")
    _add_feed(rec, "--perception-audio")
    rec.add_argument("-o", "--out", type=Path, required=True, metavar="FOLDER", help="the session folder")
    rec.add_argument("--audio", metavar="DEVICE_OR_WAV", help="the room's audio: a sounddevice input or a WAV file")
    rec.add_argument("--camera", metavar="INDEX_OR_FILE", help="a camera: an OpenCV index or a video file")
    rec.add_argument("--condition", choices=("screen", "vr"), help="which exported predictor (default: the first)")
    rec.set_defaults(handler=cmd_robot_session)
    aligner = robot_actions.add_parser("align", help="put an external camera's file on a session's clock")
    aligner.add_argument("session", type=Path, metavar="SESSION")
    aligner.add_argument("external", type=Path, metavar="EXTERNAL.mp4")
    aligner.add_argument("-o", "--out", type=Path, required=True, metavar="OUT")
    aligner.set_defaults(handler=cmd_robot_align)
    play = robot_actions.add_parser("play", help="replay a trajectory of the robot stage on a Nao")
    play.add_argument("trajectory", type=Path, metavar="TRAJECTORY.json")
    play.add_argument("--robot", required=True, metavar="URL", help="tcp://HOST:9559")
    play.add_argument(
        "--slow-to-limits",
        action="store_true",
        help="play a trajectory beyond the head's speed or acceleration limits that many times slower "
        "(default: refuse it)",
    )
    play.set_defaults(handler=cmd_robot_play)
    perceive = robot_actions.add_parser("perceive", help="a recorded session's bodies (and audio) -> a track file")
    perceive.add_argument("protocol", type=Path)
    perceive.add_argument("--bodies", required=True, metavar="FILE", help="the bodies stream: JSON lines, or -")
    perceive.add_argument("--audio", type=Path, metavar="FILE", help="the microphone array's multichannel WAV")
    perceive.add_argument("-o", "--out", type=Path, required=True, metavar="TRACKS", help="the track file written")
    perceive.add_argument("--layout", choices=("screen", "vr"), default="screen", help="whose predictor's rate")
    perceive.add_argument("--evidence", type=Path, metavar="FILE", help="also each percept's evidence, per frame")
    perceive.set_defaults(handler=cmd_robot_perceive)
    calib = robot_actions.add_parser("calibrate", help="the sensor's pose on the robot from an image of a tag on it")
    calib.add_argument("protocol", type=Path)
    calib.add_argument("--image", type=Path, required=True, metavar="FILE", help="the sensor's colour image")
    calib.add_argument("--tag-size", type=float, required=True, metavar="M", help="the tag's black square, metres")
    calib.add_argument("--intrinsics", required=True, metavar="FX,FY,CX,CY[,K1,K2,P1,P2[,K3]]")
    calib.add_argument("--tag-pose", required=True, metavar="X,Y,Z[,YAW,PITCH,ROLL]", help="the tag on the torso")
    calib.add_argument("--tag-id", type=int, default=0, metavar="N")
    calib.add_argument("--dictionary", default="DICT_4X4_50", help="OpenCV's ArUco dictionary (DICT_4X4_50)")
    calib.set_defaults(handler=cmd_robot_calibrate)

    return parser


def describe_os_error(error: OSError) -> str:
    """One line for what the operating system refused: the path(s) and the reason.

    Examples
    --------
    >>> describe_os_error(PermissionError(13, "Permission denied", "runs/demo"))
    'runs/demo: permission denied'
    >>> describe_os_error(OSError(36, "File name too long", "x" * 300)).split(": ", 1)[1]
    'file name too long (a file or folder name may have at most 255 bytes)'
    """
    reason = error.strerror or (os.strerror(error.errno) if error.errno else None) or str(error) or type(error).__name__
    reason = reason[:1].lower() + reason[1:]
    if error.errno == errno.ENAMETOOLONG:
        reason += " (a file or folder name may have at most 255 bytes)"
    elif error.errno in (errno.ENOSPC, errno.EDQUOT):
        reason += " (free some space and run again: nothing half-written was kept)"
    paths = [str(p) for p in (error.filename, error.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {reason}" if paths else reason


def _error(message: str) -> None:
    # One line, whatever the message holds.
    line = " ".join(part.strip() for part in str(message).splitlines() if part.strip())
    err_console.print(f"study: error: {line}", markup=False, highlight=False, soft_wrap=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``study`` console script.

    Returns
    -------
    int
        0 on success, 2 for an error the user can act on (one line on stderr),
        130 when interrupted (Ctrl-C).
    """
    try:
        # Inside the guard: building the parser imports the stages' configs (a second or more).
        parser = build_parser()
        args = parser.parse_args(argv)
        logging.basicConfig(
            level=logging.INFO if getattr(args, "quiet", False) else logging.WARNING,
            format="%(asctime)s %(levelname)s %(message)s",
            datefmt="%H:%M:%S",
        )
        return args.handler(args) or 0
    except (StudyError, UsageError) as error:
        _error(str(error))
        return 2
    except KeyboardInterrupt:
        _interrupted()
        return 130
    except OSError as error:
        _error(describe_os_error(error))
        return 2
    except MemoryError:
        _error("out of memory; lower the protocol's sizes (participants, scenarios, windows) or free memory")
        return 2


def _interrupted() -> None:
    try:
        err_console.print("study: interrupted", markup=False)
    except (KeyboardInterrupt, OSError):
        pass


def console_main() -> None:
    """The console script: :func:`main`'s status as the exit status, a second Ctrl-C included."""
    try:
        status = main()
    except KeyboardInterrupt:
        _interrupted()
        status = 130
    sys.exit(status)


if __name__ == "__main__":
    console_main()
