"""The survey's commands outside the runner: forms, the web app, export and import of responses.

Each takes a loaded :class:`~study.protocol.Protocol`; the ``study`` command
line wires them as ``study forms``, ``study serve``, ``study responses export``
and ``study responses import``. They write atomically (a temporary file or
folder renamed into place, one transaction for an import).

The web database is ``survey.web.database`` or, by default,
``<runs>/<name>/survey.sqlite``: beside the stage folders, never inside one,
so a rerun of the survey stage cannot replace collected answers.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import TYPE_CHECKING

from sqlalchemy.engine import make_url

from study._files import atomic_dir
from study.errors import DataError, ProtocolError
from study.seeds import derive_seed
from study.survey.config import SurveyConfig
from study.survey.counterbalance import Assignment, plan_assignments
from study.survey.forms import write_forms as _write_form_files
from study.survey.importer import import_csv
from study.survey.instrument import Questionnaire, load_questionnaire
from study.survey.storage import SurveyStore, database_url, display_url, write_csv_atomically
from study.robot.files import Video, read_blinding

if TYPE_CHECKING:  # study.protocol imports the survey config, so only for annotations
    from starlette.applications import Starlette

    from study.protocol import Protocol


STAGE = "survey"


def survey_seed(protocol: Protocol) -> int:
    """The survey stage's seed (the runner derives the same one), so web and forms agree with the stage."""
    return derive_seed(protocol.seed, STAGE)


def load_survey(config: SurveyConfig) -> Questionnaire:
    """The questionnaire of ``config``, checked against the respondent groups of the protocol.

    Raises
    ------
    ProtocolError
        If the questionnaire is malformed or its grouping question lacks a
        group the protocol counts respondents of (expert, novice).
    """
    questionnaire = load_questionnaire(config.questionnaire)
    missing = [g for g in config.respondents.counts() if g not in questionnaire.groups]
    if missing:
        raise ProtocolError(
            f"{config.questionnaire}: group_by: question {questionnaire.group_by!r} needs an option "
            f"{missing[0]!r} (survey.respondents counts that group), has {', '.join(questionnaire.groups)}"
        )
    return questionnaire


def planned(config: SurveyConfig, questionnaire: Questionnaire, seed: int) -> list[Assignment]:
    """The planned respondents' assignments (codes E01.., N01..), as in manifest.csv."""
    return plan_assignments(config.respondents.counts(), config.conditions, questionnaire.item_ids, seed)


def web_database(protocol: Protocol) -> str:
    """The SQLAlchemy URL of the protocol's web database."""
    return database_url(protocol.survey.web.database, protocol.run_dir)


def open_web_store(protocol: Protocol, videos: dict[str, Video] | None = None, must_exist: bool = False) -> SurveyStore:
    """The protocol's web database (created if needed, unless ``must_exist``)."""
    config = protocol.survey
    questionnaire = load_survey(config)
    url = web_database(protocol)
    parsed = make_url(url)
    if must_exist and parsed.get_backend_name() == "sqlite" and not Path(parsed.database or "").is_file():
        raise DataError(f"{display_url(url)}: no survey database yet; `study serve` or `study responses import` creates it")
    names = {c: v.name for c, v in videos.items()} if videos else None
    return SurveyStore(url, questionnaire, config.conditions, survey_seed(protocol), videos=names)


def write_forms(protocol: Protocol, output: Path | None = None) -> Path:
    """``study forms PROTOCOL``: one printable HTML form per planned respondent and ``manifest.csv``.

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol (its ``survey`` section and seed decide the forms).
    output : Path, optional
        The folder to write (default ``<runs>/<name>/forms``); an existing one is replaced.

    Returns
    -------
    Path
        The folder, holding ``<code>.html`` per respondent and ``manifest.csv``.
        The forms link to the robot stage's videos when it has rendered them.
    """
    config = protocol.survey
    questionnaire = load_survey(config)
    videos = read_blinding(protocol.run_dir / "robot", config.conditions)
    output = Path(output) if output is not None else protocol.run_dir / "forms"
    with atomic_dir(output) as temporary:
        _write_form_files(temporary, questionnaire, planned(config, questionnaire, survey_seed(protocol)),
                          videos, config.forms.embed_videos)
    return output


def admin_token(protocol: Protocol) -> tuple[str, bool]:
    """The admin token (protocol, then environment) and whether it was configured.

    Without either, a random token is made for this server's lifetime.
    """
    web = protocol.survey.web
    token = os.environ.get(web.admin_token_env) or web.admin_token
    if token:
        return token, True
    return secrets.token_urlsafe(18), False


def build_app(protocol: Protocol, token: str | None = None) -> Starlette:
    """The survey web app of ``protocol`` over its web database and the robot stage's videos.

    Raises
    ------
    DataError
        If the robot stage has not rendered the videos (no ``blinding.json``).
    """
    from study.survey.web import create_app

    config = protocol.survey
    robot_dir = protocol.run_dir / "robot"
    videos = read_blinding(robot_dir, config.conditions)
    if videos is None:
        source = protocol.source or protocol.name
        raise DataError(f"{robot_dir / 'blinding.json'}: not found; the survey shows the robot videos, "
                        f"render them first with `study run {source} --until robot`")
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
    print(f"survey: http://{host}:{port}/  (answers go to {display_url(web_database(protocol))})", flush=True)
    if configured:
        print(f"admin:  http://{host}:{port}/admin  (token from {protocol.survey.web.admin_token_env} or the protocol)", flush=True)
    else:
        print(f"admin:  http://{host}:{port}/admin?token={token}  (random token for this run; set "
              f"{protocol.survey.web.admin_token_env} to choose one)", flush=True)
    uvicorn.run(app, host=host, port=port, log_level="info", access_log=False)


def export_responses(protocol: Protocol, output: Path | None = None) -> Path:
    """``study responses export PROTOCOL [-o FILE]``: the web database as the long CSV.

    Parameters
    ----------
    protocol : Protocol
    output : Path, optional
        Default ``<runs>/<name>/web_responses.csv``.

    Returns
    -------
    Path
        The CSV: one row per answer of each complete respondent (respondent,
        knowledge, demographics, sequence, video_position, video, model,
        statement, subscale, statement_position, score, score_coded, timestamps).
    """
    output = Path(output) if output is not None else protocol.run_dir / "web_responses.csv"
    with open_web_store(protocol, must_exist=True) as store:
        return write_csv_atomically(store.long_table(), output)


def import_responses(protocol: Protocol, csv_path: Path) -> int:
    """``study responses import PROTOCOL CSV``: add an online form tool's export to the web database.

    Rows are mapped by ``survey.import`` and validated like web submissions;
    the file is stored in one transaction, so a bad row stores nothing.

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
    videos = read_blinding(protocol.run_dir / "robot", config.conditions)
    with open_web_store(protocol, videos) as store:
        assignments = {a.code: a for a in planned(config, store.questionnaire, survey_seed(protocol))}
        return import_csv(store, Path(csv_path), config.import_, assignments)
