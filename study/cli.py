"""The ``study`` command line: argument parsing and printing only.

Each sub-command calls one function of :mod:`study.runner` or
:mod:`study.commands` and prints what it returns.

Errors a user can cause (:class:`~study.errors.StudyError`) print one line on
stderr and exit with status 2; anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from study import __version__
from study.errors import StudyError

console = Console()
err_console = Console(stderr=True)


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
            console.print(f"Report: {_relative(report.output / 'index.html')}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from study.protocol import load_protocol

    for path in args.protocols:
        protocol = load_protocol(path)
        console.print(
            f"{path}: ok ({protocol.name}, experiments: {', '.join(n for n, _ in protocol.experiments.items())})"
        )
    return 0


def cmd_models(args: argparse.Namespace) -> int:
    from study.commands.models import print_models
    from study.protocol import load_protocol

    print_models(load_protocol(args.protocol), console)
    return 0


def cmd_forms(args: argparse.Namespace) -> int:
    from study.commands.survey import write_forms
    from study.protocol import load_protocol

    folder = write_forms(load_protocol(args.protocol), output=args.output)
    console.print(f"forms written to {_relative(folder)}/")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from study.commands.survey import serve
    from study.protocol import load_protocol

    serve(load_protocol(args.protocol), host=args.host, port=args.port)
    return 0


def cmd_responses_export(args: argparse.Namespace) -> int:
    from study.commands.survey import export_responses
    from study.protocol import load_protocol

    path = export_responses(load_protocol(args.protocol), args.output)
    console.print(f"responses exported to {_relative(path)}")
    return 0


def cmd_responses_import(args: argparse.Namespace) -> int:
    from study.commands.survey import import_responses
    from study.protocol import load_protocol

    count = import_responses(load_protocol(args.protocol), args.file)
    console.print(f"{count} responses imported from {args.file}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from study.commands.report import build_reports

    path = build_reports(args.protocols)
    console.print(f"report: {_relative(path)}")
    return 0


def cmd_init(args: argparse.Namespace) -> int:
    from study.commands.init import init_study

    folder = init_study(args.folder, design=args.design)
    console.print(
        f"study folder written to {_relative(folder)}/; edit it, then run "
        f"`study validate {_relative(folder / 'protocol.yaml')}`"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    from study.runner import STAGE_ORDER

    parser = argparse.ArgumentParser(prog="study", description="Run a gaze study from one YAML protocol.")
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
        default=[],
        choices=STAGE_ORDER,
        help="rerun this stage even if it is up to date (repeatable)",
    )
    run.add_argument("--quiet", action="store_true", help="log lines instead of progress bars")
    run.set_defaults(handler=cmd_run)

    validate = commands.add_parser("validate", help="check protocol files without running anything")
    validate.add_argument("protocols", type=Path, nargs="+")
    validate.set_defaults(handler=cmd_validate)

    models = commands.add_parser("models", help="list the configured gaze models with their parameter counts")
    models.add_argument("protocol", type=Path)
    models.set_defaults(handler=cmd_models)

    forms = commands.add_parser("forms", help="write one printable questionnaire form per respondent code")
    forms.add_argument("protocol", type=Path)
    forms.add_argument("-o", "--output", type=Path, help="folder for the forms (default: in the run folder)")
    forms.set_defaults(handler=cmd_forms)

    serve = commands.add_parser("serve", help="serve the survey web app")
    serve.add_argument("protocol", type=Path)
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.set_defaults(handler=cmd_serve)

    responses = commands.add_parser("responses", help="export or import questionnaire responses")
    actions = responses.add_subparsers(dest="action", required=True, metavar="ACTION")
    export = actions.add_parser("export", help="write all stored responses as a long-format CSV")
    export.add_argument("protocol", type=Path)
    export.add_argument("-o", "--output", type=Path, help="CSV file (default: in the run folder)")
    export.set_defaults(handler=cmd_responses_export)
    imported = actions.add_parser("import", help="store responses from another tool's CSV export")
    imported.add_argument("protocol", type=Path)
    imported.add_argument("file", type=Path)
    imported.set_defaults(handler=cmd_responses_import)

    report = commands.add_parser("report", help="build a protocol's HTML report, or a comparison of several")
    report.add_argument("protocols", type=Path, nargs="+")
    report.set_defaults(handler=cmd_report)

    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``study`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if getattr(args, "quiet", False) else logging.WARNING,
        format="%(asctime)s %(levelname)s %(message)s",
        datefmt="%H:%M:%S",
    )
    try:
        return args.handler(args) or 0
    except StudyError as error:
        err_console.print(f"study: error: {error}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except KeyboardInterrupt:
        err_console.print("study: interrupted", markup=False)
        return 130


if __name__ == "__main__":
    sys.exit(main())
