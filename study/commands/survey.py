"""The survey's commands outside the runner: forms, the web app, export and import of responses.

Each takes a loaded :class:`~study.protocol.Protocol`; :mod:`study.cli` wires
them as ``study forms``, ``study serve``, ``study responses export`` and
``study responses import``. They ask :mod:`study.runner` where the robot stage
wrote its videos and which seed the survey stage runs with, so that the forms,
the web app's statement orders and an import agree with the stage. They write
atomically (a temporary file or folder renamed into place, one transaction for
an import).

The web database is ``survey.web.database`` or, by default,
``<runs>/<name>/survey.sqlite``: beside the stage folders, never inside one,
so a rerun of the survey stage cannot replace collected answers.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import TYPE_CHECKING

from study._files import atomic_dir, check_output_dir, check_output_file
from study.errors import DataError
from study.protocol import Protocol
from study.robot.files import BLINDING, Video, read_blinding
from study.runner import stage_dir, stage_seed
from study.survey.forms import write_forms as write_form_files
from study.survey.importer import import_csv
from study.survey.plan import load_survey, planned
from study.survey.storage import SurveyStore, database_exists, database_url, display_url, write_csv_atomically

if TYPE_CHECKING:  # starlette is imported only by the commands that build the app
    from starlette.applications import Starlette

__all__ = [
    "admin_token",
    "build_app",
    "export_responses",
    "import_responses",
    "open_web_store",
    "serve",
    "web_database",
    "write_forms",
]


def web_database(protocol: Protocol) -> str:
    """The SQLAlchemy URL of the protocol's web database (``survey.web.database`` or the run's ``survey.sqlite``)."""
    return database_url(protocol.survey.web.database, protocol.run_dir)


def _videos(protocol: Protocol) -> dict[str, Video] | None:
    """The robot stage's blinded video of each survey condition, or None before it has rendered them."""
    return read_blinding(stage_dir(protocol, "robot"), protocol.survey.conditions)


def open_web_store(protocol: Protocol, videos: dict[str, Video] | None = None, must_exist: bool = False) -> SurveyStore:
    """The protocol's web database (created if needed, unless ``must_exist``).

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol.
    videos : dict of str to Video, optional
        The robot stage's videos, whose blinded names are recorded with each new assignment.
    must_exist : bool
        Refuse a database that does not exist yet (for commands that only read answers).

    Returns
    -------
    SurveyStore
        Open; the caller closes it (it is a context manager).

    Raises
    ------
    DataError
        If ``must_exist`` and there is no SQLite file yet.
    """
    config = protocol.survey
    url = web_database(protocol)
    if must_exist and not database_exists(url):
        raise DataError(
            f"{display_url(url)}: no survey database yet; `study serve` or `study responses import` creates it"
        )
    names = {c: v.name for c, v in videos.items()} if videos else None
    return SurveyStore(url, load_survey(config), config.conditions, stage_seed(protocol, "survey"), videos=names)


def write_forms(protocol: Protocol, output: Path | None = None, *, force: bool = False) -> Path:
    """``study forms PROTOCOL``: one printable HTML form per planned respondent and ``manifest.csv``.

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol (its ``survey`` section and seed decide the forms).
    output : Path, optional
        The folder to write (default ``<runs>/<name>/forms``). An existing one
        is replaced only if it is empty or an earlier ``study forms`` wrote it
        (its ``.study-output`` marker), else only with ``force``.
    force : bool
        Replace an output folder with other content (``--force``).

    Returns
    -------
    Path
        The folder, holding ``<code>.html`` per respondent and ``manifest.csv``.
        The forms link to the robot stage's videos when it has rendered them.

    Raises
    ------
    StudyError
        If ``output`` is a file, the current folder, or a folder ``study
        forms`` did not write (without ``force``); nothing is changed then.
    """
    # Checked before anything is written: a folder the user named keeps its content unless it is ours.
    output = check_output_dir(output, "study forms", force=force) if output is not None else protocol.run_dir / "forms"
    config = protocol.survey
    questionnaire = load_survey(config)
    plan = planned(config, questionnaire, stage_seed(protocol, "survey"))
    with atomic_dir(output, marker="study forms") as temporary:
        write_form_files(temporary, questionnaire, plan, _videos(protocol), config.forms.embed_videos)
    return output


def admin_token(protocol: Protocol) -> tuple[str, bool]:
    """The admin token (environment, then protocol) and whether it was configured.

    Without either, a random token is made for this server's lifetime.
    """
    web = protocol.survey.web
    token = os.environ.get(web.admin_token_env) or web.admin_token
    if token:
        return token, True
    return secrets.token_urlsafe(18), False


def build_app(protocol: Protocol, token: str | None = None) -> Starlette:
    """The survey web app of ``protocol`` over its web database and the robot stage's videos.

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol.
    token : str, optional
        The admin token (default: :func:`admin_token`).

    Returns
    -------
    starlette.applications.Starlette

    Raises
    ------
    DataError
        If the robot stage has not rendered the videos (no ``blinding.json``).
    """
    # Imported here: starlette and jinja2 are needed only by the commands that serve the app.
    from study.survey.web import create_app

    videos = _videos(protocol)
    if videos is None:
        source = protocol.source or protocol.name
        raise DataError(
            f"{stage_dir(protocol, 'robot') / BLINDING}: not found; the survey shows the robot videos, "
            f"render them first with `study run {source} --until robot`"
        )
    store = open_web_store(protocol, videos)
    return create_app(store, videos, token or admin_token(protocol)[0])


def serve(protocol: Protocol, host: str = "127.0.0.1", port: int = 8000) -> None:
    """``study serve PROTOCOL [--host 127.0.0.1] [--port 8000]``: run the survey web app until interrupted.

    Respondents start at ``http://HOST:PORT/``; the researcher's overview is
    ``/admin`` and the long export ``/admin/responses.csv`` (admin token
    needed: ``survey.web.admin_token`` or the variable named by
    ``survey.web.admin_token_env``; without either a random one is printed).
    """
    import uvicorn

    token, configured = admin_token(protocol)
    app = build_app(protocol, token)
    variable = protocol.survey.web.admin_token_env
    print(f"survey: http://{host}:{port}/  (answers go to {display_url(web_database(protocol))})", flush=True)
    if configured:
        print(f"admin:  http://{host}:{port}/admin  (token from {variable} or the protocol)", flush=True)
    else:
        print(
            f"admin:  http://{host}:{port}/admin?token={token}  (random token for this run; set "
            f"{variable} to choose one)",
            flush=True,
        )
    uvicorn.run(app, host=host, port=port, log_level="info", access_log=False)


def export_responses(protocol: Protocol, output: Path | None = None, *, force: bool = False) -> Path:
    """``study responses export PROTOCOL [-o FILE]``: the web database as the long CSV.

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol.
    output : Path, optional
        Default ``<runs>/<name>/web_responses.csv``. An existing file is
        replaced only if it is an earlier export (its header), else only with
        ``force``; a folder never.
    force : bool
        Replace an output file that is not an earlier export (``--force``).

    Returns
    -------
    Path
        The CSV: one row per answer of each complete respondent (respondent,
        knowledge, demographics, sequence, video_position, video, model,
        statement, subscale, statement_position, score, score_coded, timestamps).

    Raises
    ------
    DataError
        If there is no web database yet.
    StudyError
        If ``output`` is a folder, or a file that is not an earlier export (without ``force``).
    """
    if output is not None:
        output = check_output_file(output, "study responses export", "respondent,source,", force=force)
    output = Path(output) if output is not None else protocol.run_dir / "web_responses.csv"
    with open_web_store(protocol, must_exist=True) as store:
        return write_csv_atomically(store.long_table(), output)


def import_responses(protocol: Protocol, file: Path) -> int:
    """``study responses import PROTOCOL CSV``: add an online form tool's export to the web database.

    Rows are mapped by ``survey.import`` and validated like web submissions;
    the file is stored in one transaction, so a bad row stores nothing.

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol.
    file : Path
        The form tool's CSV export, one row per respondent code of ``manifest.csv``.

    Returns
    -------
    int
        The number of respondents imported.

    Raises
    ------
    DataError
        ``file:line: column 'x': ...`` for the first bad row.
    """
    config = protocol.survey
    with open_web_store(protocol, _videos(protocol)) as store:
        assignments = {a.code: a for a in planned(config, store.questionnaire, stage_seed(protocol, "survey"))}
        return import_csv(store, Path(file), config.import_, assignments)
