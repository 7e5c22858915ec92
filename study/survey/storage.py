"""The response database: respondents, their assignments and their answers (SQLAlchemy Core).

SQLite by default (WAL journal, ``synchronous=FULL``), or any SQLAlchemy URL.
Every submitted part of the survey (consent, demographics, the ratings of one
video) is one transaction that is committed before the caller answers, so an
answer acknowledged to a respondent survives the server being killed.

A respondent is known by a code (``W0001`` for the web, ``E01``/``N01`` for
planned respondents) and holds a secret token (only its SHA-256 is stored).
Each part can be submitted once: the respondent's ``step`` is advanced with a
compare-and-set update in the same transaction that stores the answers, so a
double click, a replayed request or a second tab is refused rather than stored
twice.

A web respondent's video order is balanced by completions: the least-filled
design row of their group, counting the completed respondents and those
whose last submission lies within ``active_timeout`` (psiTurk's rule), so a
respondent who drops out frees their order once the timeout has passed,
while one who comes back keeps theirs. Quotas per group and overall count the
same respondents. The panel's identifiers live in a table of their own.

The web app, the simulator and the importer all store through
:class:`SurveyStore`: one code path, one validation.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import secrets
import sqlite3
import threading
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from sqlalchemy import (
    JSON,
    Column,
    ForeignKey,
    Integer,
    MetaData,
    String,
    Table,
    Text,
    UniqueConstraint,
    create_engine,
    delete,
    event,
    insert,
    inspect,
    select,
    text,
    update,
)
from sqlalchemy.engine import Connection, Engine, make_url
from sqlalchemy.exc import ArgumentError, IntegrityError, OperationalError

from study.errors import DataError, ProtocolError
from study.survey.counterbalance import Assignment, assign, least_filled, sequence_labels
from study.survey.export import neutralise_formulas
from study.survey.files import ANSWER_COLUMNS, ANSWER_KEYS, ANSWER_TIMES
from study.survey.instrument import Questionnaire
from study.survey.validation import parse_demographics, parse_ratings

metadata = MetaData()

respondents_table = Table(
    "respondents",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("code", String(32), nullable=False, unique=True),
    Column("token_sha256", String(64), nullable=False, unique=True),
    Column("source", String(16), nullable=False),  # web, import, simulate
    # How the video order was chosen: "web" (next free slot of the group at the
    # demographics page) or "planned" (from the code, as in manifest.csv).
    Column("pool", String(8), nullable=False),
    Column("balance_group", String(40)),
    Column("slot", Integer),
    Column("knowledge", String(40)),
    Column("sequence", String(26)),
    Column("conditions", JSON),  # condition at each video position
    Column("videos", JSON),  # blinded video name at each position (None without videos)
    Column("permutations", JSON),  # item ids in the order shown, per position
    Column("demographics", JSON),
    Column("step", Integer, nullable=False),  # parts done: 0 consent, 1 demographics, 1 + p video p
    Column("started_at", String(32), nullable=False),
    Column("submitted_at", String(32)),
    # The last stored part: an incomplete respondent holds their video order for survey.web.active_timeout_min.
    Column("last_seen_at", String(32)),
    Column("language", String(16)),  # the language the pages were shown in
    # Per-page seconds, seconds of each video watched, answers to the attention checks (see study.survey.quality).
    Column("quality", JSON),
    UniqueConstraint("pool", "balance_group", "slot", name="one_respondent_per_slot"),
)

answers_table = Table(
    "answers",
    metadata,
    Column("respondent_id", Integer, ForeignKey("respondents.id"), primary_key=True),
    Column("video_position", Integer, primary_key=True),
    Column("statement", String(40), primary_key=True),
    Column("model", String(40), nullable=False),
    Column("statement_position", Integer, nullable=False),
    Column("score", Integer, nullable=False),
    Column("answered_at", String(32), nullable=False),
)

# Apart from the answers: the panel's identifiers are a pseudonymisation link, deleted when the study
# closes (SurveyStore.forget_panel_links), after which the answers are anonymous.
panel_links_table = Table(
    "panel_links",
    metadata,
    Column("respondent_id", Integer, ForeignKey("respondents.id"), primary_key=True),
    Column("panel", String(16), nullable=False),  # prolific, sona, generic
    Column("participant", String(64), nullable=False),
    Column("study", String(64)),
    Column("session", String(64)),
)

meta_table = Table(
    "survey_meta",
    metadata,
    Column("key", String(40), primary_key=True),
    Column("value", Text, nullable=False),
)


_ASSIGN_LOCK_KEY = 0x5375727679  # the PostgreSQL advisory lock that serialises assignments ("Survy")


class UnknownRespondent(DataError):
    """No respondent holds this token."""


class AlreadySubmitted(DataError):
    """This part of the survey has been submitted before (double submission or replay)."""


class NotYet(DataError):
    """A part was submitted before the parts that come first."""


class QuotaFull(DataError):
    """The respondent's knowledge group (or the whole survey) has as many respondents as its quota."""


@dataclass(frozen=True)
class Respondent:
    """A respondent as stored: assignment, demographics and progress."""

    id: int
    code: str
    source: str
    knowledge: str | None
    sequence: str | None
    conditions: tuple[str, ...] | None
    videos: tuple[str | None, ...] | None
    permutations: tuple[tuple[str, ...], ...] | None
    demographics: Mapping[str, Any] | None
    step: int
    started_at: str
    submitted_at: str | None
    last_seen_at: str | None = None
    language: str | None = None
    quality: Mapping[str, Any] | None = None

    @property
    def complete(self) -> bool:
        """Whether every part has been submitted."""
        return self.submitted_at is not None

    @property
    def next_part(self) -> str | int:
        """``"demographics"``, the next video position (1-based) or ``"done"``."""
        if self.step == 0:
            return "demographics"
        if self.complete:
            return "done"
        return self.step


def database_url(database: str | None, run_dir: Path) -> str:
    """The SQLAlchemy URL of the web database: ``database`` or SQLite at ``run_dir/survey.sqlite``.

    The default lies beside the stage folders, never inside one: a rerun of the
    survey stage replaces its folder, and must not take collected answers with it.
    """
    return database or f"sqlite:///{(Path(run_dir) / 'survey.sqlite').resolve()}"


def display_url(url: str) -> str:
    """A URL fit for messages: the password hidden, SQLite shown as its file."""
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite" and parsed.database:
        return parsed.database
    return parsed.render_as_string(hide_password=True)


def database_exists(url: str) -> bool:
    """Whether the database at ``url`` may already hold answers: an SQLite file that exists, or any server.

    Opening a missing SQLite file would create an empty database; a command
    that only reads answers refuses instead. A server database cannot be told
    apart from here without connecting, so it counts as existing (and so does
    a malformed URL, which :class:`SurveyStore` then refuses with its message).
    """
    try:
        parsed = make_url(url)
    except ArgumentError:
        return True
    return parsed.get_backend_name() != "sqlite" or Path(parsed.database or "").is_file()


_ASSIGNMENT_LOCK = 0x5375_7276  # the PostgreSQL advisory lock key of assignments ("Surv")
_CODE_ALPHABET = "ABCDEFGHJKMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I/L: read aloud or typed without mistakes


def web_code() -> str:
    """A random respondent code for a web respondent, ``W`` and 8 characters (40 bits).

    Random, not sequential: a code on the thanks page tells nothing about
    how many took part or which code another respondent holds.
    """
    return "W" + "".join(secrets.choice(_CODE_ALPHABET) for _ in range(8))


def _create_private(path: Path) -> None:
    """Create an SQLite database file readable and writable by its owner only (SQLite gives its journals the same).

    An existing file keeps its mode: the researcher may have chosen another.
    """
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except FileExistsError:
        pass


def _missing_driver(url: Any, error: ImportError) -> str:
    """One line for a database URL whose driver is not installed."""
    backend = url.get_backend_name()
    hint = (
        "pip install 'study[postgres]' (psycopg) and write postgresql://..."
        if backend == "postgresql"
        else "install its driver"
    )
    return (
        f"survey.web.database: {url.render_as_string(hide_password=True)} needs the {backend} driver "
        f"{(error.name or url.get_driver_name())!r}, which is not installed; {hint}"
    )


def _utc_now() -> _dt.datetime:
    return _dt.datetime.now(_dt.UTC)


def _hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class SurveyStore:
    """The response database of one survey.

    Parameters
    ----------
    url : str
        SQLAlchemy URL (``sqlite:///path/responses.sqlite``, ``postgresql://...``).
    questionnaire : Questionnaire
        The instrument; a database is bound to one instrument and one set of conditions.
    conditions : sequence of str
        The video conditions, A first.
    seed : int
        The survey stage seed (statement orders of web respondents derive from it).
    videos : mapping of str to str, optional
        Condition -> blinded video name, recorded with each assignment.
    clock : callable, optional
        Returns the current time (a timezone-aware datetime); the simulator passes its own.
    active_timeout : datetime.timedelta, optional
        How long an incomplete respondent holds their video order and quota place
        after their last submission (default 60 minutes).
    quotas : mapping of str to int, optional
        Most respondents (completed plus active) per knowledge group.
    quota_total : int, optional
        Most respondents (completed plus active) overall.

    Raises
    ------
    ProtocolError
        If the URL is malformed, the database cannot be opened, or it holds
        answers to another questionnaire or other conditions.
    """

    def __init__(
        self,
        url: str,
        questionnaire: Questionnaire,
        conditions: Sequence[str],
        seed: int,
        videos: Mapping[str, str] | None = None,
        clock: Callable[[], _dt.datetime] | None = None,
        active_timeout: _dt.timedelta = _dt.timedelta(minutes=60),
        quotas: Mapping[str, int] | None = None,
        quota_total: int | None = None,
    ) -> None:
        self.active_timeout = active_timeout
        self.quotas = dict(quotas or {})
        self.quota_total = quota_total
        self.questionnaire = questionnaire
        self.conditions = tuple(conditions)
        self.seed = seed
        self.videos = dict(videos) if videos else None
        self.clock = clock or _utc_now
        self.url = url
        self._batch: Connection | None = None
        # One assignment at a time inside this process; across processes the
        # unique (pool, group, slot) constraint and a retry keep slots distinct.
        self._assign_lock = threading.Lock()
        self.engine = self._connect(url)
        try:
            with self._begin() as conn:
                metadata.create_all(conn)
                _add_missing_columns(conn)
                self._check_meta(conn)
        except OperationalError as error:
            self.engine.dispose()
            raise ProtocolError(f"{display_url(url)}: cannot open the response database: {error.orig}") from None
        except BaseException:
            self.engine.dispose()
            raise

    # ------------------------------------------------------------ set-up

    @staticmethod
    def _connect(url: str) -> Engine:
        try:
            parsed = make_url(url)
        except ArgumentError:
            raise ProtocolError(f"survey.web.database: not a database URL: {url!r}") from None
        if parsed.get_backend_name() != "sqlite":
            try:
                return create_engine(url, pool_pre_ping=True)
            except ImportError as error:
                raise ProtocolError(_missing_driver(parsed, error)) from None
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
            _create_private(Path(parsed.database))
        engine = create_engine(url, connect_args={"timeout": 30})

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_connection: Any, _record: Any) -> None:
            # Take transaction control from pysqlite, so that BEGIN IMMEDIATE below is ours.
            dbapi_connection.isolation_level = None
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            # FULL: a committed submission survives a power cut too, not only a killed process.
            cursor.execute("PRAGMA synchronous=FULL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.close()

        @event.listens_for(engine, "begin")
        def _begin_immediate(conn: Connection) -> None:
            # Take the write lock at BEGIN: two submissions never read the same
            # step or slot and then both write.
            conn.exec_driver_sql("BEGIN IMMEDIATE")

        return engine

    def _check_meta(self, conn: Connection) -> None:
        expected = {
            "questionnaire": self.questionnaire.id,
            "questionnaire_sha256": self.questionnaire.digest,
            "conditions": json.dumps(list(self.conditions)),
        }
        stored = dict(conn.execute(select(meta_table.c.key, meta_table.c.value)).all())
        if not stored:
            conn.execute(insert(meta_table), [{"key": k, "value": v} for k, v in expected.items()])
            return
        for key, value in expected.items():
            if stored.get(key) != value:
                raise ProtocolError(
                    f"{display_url(self.url)}: holds answers for {key} {stored.get(key)!r}, "
                    f"but the protocol has {value!r}; set survey.web.database to another database"
                )

    def close(self) -> None:
        """Release the database connections."""
        self.engine.dispose()

    def __enter__(self) -> SurveyStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def _begin(self) -> Iterator[Connection]:
        if self._batch is not None:
            yield self._batch
            return
        with self.engine.begin() as conn:
            yield conn

    @contextmanager
    def batch(self) -> Iterator[SurveyStore]:
        """Run several submissions as one transaction: all are stored, or none (batches nest).

        Examples
        --------
        >>> with store.batch():  # doctest: +SKIP
        ...     for row in rows:
        ...         store.start("import", assignment)
        """
        if self._batch is not None:  # inside a batch already: part of that transaction
            yield self
            return
        with self.engine.begin() as conn:
            self._batch = conn
            try:
                yield self
            finally:
                self._batch = None

    def _now(self) -> str:
        return self.clock().astimezone(_dt.UTC).isoformat(timespec="seconds")

    # ------------------------------------------------------------ submissions

    def start(
        self,
        source: str,
        assignment: Assignment | None = None,
        token: str | None = None,
        language: str | None = None,
        panel: Mapping[str, str | None] | None = None,
    ) -> str:
        """Register a respondent who has given consent; returns their secret token.

        Parameters
        ----------
        source : str
            ``"web"``, ``"import"`` or ``"simulate"``.
        assignment : Assignment, optional
            A planned assignment (its code names the respondent). Without one
            the respondent gets a ``W`` code and the least-filled counterbalanced
            order of their group once they state it on the demographics page.
        token : str, optional
            The token to use (default: 32 random URL-safe characters).
        language : str, optional
            The language the pages are shown in (``en``, ``fa``).
        panel : mapping, optional
            The recruitment panel's identifiers (``panel``, ``participant``,
            ``study``, ``session``), stored in the panel link table, apart from the answers.

        Raises
        ------
        AlreadySubmitted
            If a respondent with this code already exists.
        """
        token = token or secrets.token_urlsafe(24)
        row: dict[str, Any] = {
            "token_sha256": _hash_token(token),
            "source": source,
            "step": 0,
            "started_at": self._now(),
            "language": language,
        }
        row["last_seen_at"] = row["started_at"]
        if assignment is not None:
            row |= {
                "code": assignment.code,
                "pool": "planned",
                "balance_group": assignment.group,
                "slot": assignment.slot,
                **self._assignment_columns(assignment),
            }
        else:
            row |= {"code": web_code(), "pool": "web"}
        try:
            with self._begin() as conn:
                if (
                    assignment is not None
                    and conn.execute(
                        select(respondents_table.c.id).where(respondents_table.c.code == assignment.code)
                    ).first()
                ):
                    raise AlreadySubmitted(f"respondent {assignment.code} has already been stored")
                new_id = conn.execute(insert(respondents_table).values(**row)).inserted_primary_key[0]
                if panel is not None:
                    conn.execute(insert(panel_links_table).values(respondent_id=new_id, **panel))
        except IntegrityError:
            raise AlreadySubmitted("this respondent has already been stored") from None
        return token

    def _assignment_columns(self, assignment: Assignment) -> dict[str, Any]:
        return {
            "sequence": assignment.sequence,
            "conditions": list(assignment.conditions),
            "videos": [self.videos.get(c) for c in assignment.conditions] if self.videos else None,
            "permutations": [list(p) for p in assignment.permutations],
        }

    def get(self, token: str) -> Respondent:
        """The respondent who holds ``token``.

        Raises
        ------
        UnknownRespondent
        """
        with self._begin() as conn:
            return self._load(conn, token)

    def _load(self, conn: Connection, token: str) -> Respondent:
        row = (
            conn.execute(select(respondents_table).where(respondents_table.c.token_sha256 == _hash_token(token)))
            .mappings()
            .first()
        )
        if row is None:
            raise UnknownRespondent("unknown or expired survey link")
        return _respondent(row)

    def submit_demographics(self, token: str, form: Mapping[str, str], allowed: Iterable[str] = ()) -> Respondent:
        """Validate and store the demographics; web respondents get their video order now.

        Parameters
        ----------
        token : str
            The respondent's token.
        form : mapping of str to str
            The submitted fields (see :func:`~study.survey.validation.parse_demographics`).
        allowed : iterable of str
            Hidden field names to ignore.

        Returns
        -------
        Respondent
            As stored, with the assignment.

        Raises
        ------
        FormError, UnknownRespondent, AlreadySubmitted
        """
        values = parse_demographics(self.questionnaire, form, allowed)
        group = values[self.questionnaire.group_by]
        for attempt in range(6):
            try:
                with self._assign_lock, self._begin() as conn:
                    if conn.dialect.name == "postgresql":
                        # One assignment at a time across server processes, as SQLite's BEGIN IMMEDIATE
                        # gives: the counts read are those the row is chosen by (released at commit).
                        conn.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": _ASSIGN_LOCK_KEY})
                    respondent = self._load(conn, token)
                    if respondent.step != 0:
                        raise AlreadySubmitted("the demographics have already been submitted")
                    now = self._now()
                    quality = self._page_time(respondent, "demographics", now)
                    changes: dict[str, Any] = {
                        "knowledge": group,
                        "demographics": values,
                        "step": 1,
                        "last_seen_at": now,
                        "quality": quality,
                    }
                    if respondent.conditions is None:
                        self._serialise_assignments(conn)
                        self._check_quota(conn, str(group))
                        assignment = self._next_assignment(conn, respondent.code, str(group))
                        changes |= {"balance_group": assignment.group, "slot": assignment.slot}
                        changes |= self._assignment_columns(assignment)
                    done = conn.execute(
                        update(respondents_table)
                        .where(respondents_table.c.id == respondent.id, respondents_table.c.step == 0)
                        .values(**changes)
                    )
                    if done.rowcount != 1:
                        raise AlreadySubmitted("the demographics have already been submitted")
                    return self._load(conn, token)
            except IntegrityError:
                # Another process took the same slot between our read and write: take the next.
                if self._batch is not None or attempt == 5:
                    raise
        raise RuntimeError("no free counterbalancing slot after 6 attempts")

    @staticmethod
    def _serialise_assignments(conn: Connection) -> None:
        """One assignment at a time across server processes, until this transaction ends.

        SQLite's ``BEGIN IMMEDIATE`` serialises already. On PostgreSQL, under
        READ COMMITTED, concurrent respondents would all count the same filled
        cells and quota places: 8 at once took the same slot and one of them
        ran out of retries. A transaction-level advisory lock makes them take turns.
        """
        if conn.dialect.name == "postgresql":
            conn.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": _ASSIGNMENT_LOCK})

    def _holding(self, conn: Connection, group: str | None = None) -> list[Mapping[str, Any]]:
        """The assigned web respondents (of ``group``) with whether each holds their order now."""
        query = select(
            respondents_table.c.slot,
            respondents_table.c.balance_group,
            respondents_table.c.sequence,
            respondents_table.c.submitted_at,
            respondents_table.c.last_seen_at,
            respondents_table.c.started_at,
        ).where(respondents_table.c.pool == "web", respondents_table.c.slot.is_not(None))
        if group is not None:
            query = query.where(respondents_table.c.balance_group == group)
        cutoff = (self.clock() - self.active_timeout).astimezone(_dt.UTC).isoformat(timespec="seconds")
        return [
            {**row, "holds": row["submitted_at"] is not None or (row["last_seen_at"] or row["started_at"]) >= cutoff}
            for row in conn.execute(query).mappings()
        ]

    def _check_quota(self, conn: Connection, group: str) -> None:
        if group not in self.quotas and self.quota_total is None:
            return
        holding = [row for row in self._holding(conn) if row["holds"]]
        if group in self.quotas and sum(row["balance_group"] == group for row in holding) >= self.quotas[group]:
            raise QuotaFull(f"the {group} group is full")
        if self.quota_total is not None and len(holding) >= self.quota_total:
            raise QuotaFull("the survey is full")

    def _next_assignment(self, conn: Connection, code: str, group: str) -> Assignment:
        # Balance by completions: the least-filled design row of the group, counting the completed
        # respondents and those active within the timeout (psiTurk's rule). A respondent who dropped
        # out frees their row once the timeout has passed; one who returns keeps their order.
        rows = self._holding(conn, group)
        labels = sequence_labels(len(self.conditions))
        filled = Counter(row["sequence"] for row in rows if row["holds"])
        dealt = Counter(row["sequence"] for row in rows)
        # Slots count assignments; a new one is always above every slot taken, so two concurrent
        # assignments that read the same rows collide on the unique slot and the later one retries
        # (and then sees the earlier one's row): race-safe on SQLite and on PostgreSQL alike.
        slot = max((row["slot"] for row in rows), default=-1) + 1
        row = least_filled(labels, filled, dealt)
        return assign(code, group, slot, self.conditions, self.questionnaire.item_ids, self.seed, row=row)

    def _page_time(self, respondent: Respondent, page: str, now: str, **extra: Any) -> dict[str, Any]:
        """The respondent's quality record with the seconds spent on ``page`` (since the last submission)."""
        quality = {key: dict(value) for key, value in (respondent.quality or {}).items()}
        since = respondent.last_seen_at or respondent.started_at
        seconds = (_dt.datetime.fromisoformat(now) - _dt.datetime.fromisoformat(since)).total_seconds()
        quality.setdefault("seconds", {})[page] = seconds
        for key, value in extra.items():
            if value:
                quality.setdefault(key, {}).update(value)
        return quality

    def submit_ratings(
        self,
        token: str,
        position: int,
        form: Mapping[str, str],
        allowed: Iterable[str] = (),
        watched: float | None = None,
    ) -> Respondent:
        """Validate and store the ratings of the video at ``position`` (1-based).

        The last video's ratings complete the survey: ``submitted_at`` is set in
        the same transaction. The answers to the questionnaire's attention checks
        of this video are fields of ``form`` too; they are validated like the
        statements and kept in the respondent's quality record, not among the answers.
        ``watched`` is the seconds of the video the browser played.

        Raises
        ------
        FormError, UnknownRespondent, AlreadySubmitted, NotYet
        """
        with self._begin() as conn:
            respondent = self._load(conn, token)
            if respondent.conditions is None or respondent.permutations is None:
                raise NotYet("please answer the questions about yourself first")
            if not 1 <= position <= len(respondent.conditions):
                raise NotYet(f"there is no video {position}")
            if respondent.step > position:
                raise AlreadySubmitted(f"the answers about video {position} have already been submitted")
            if respondent.step < position:
                raise NotYet(f"please answer the questions about video {respondent.step} first")
            order = respondent.permutations[position - 1]
            # A form tool's export has no columns for the checks (the printed forms do not show them).
            checks = [
                c.id for c in self.questionnaire.checks_of(position) if respondent.source != "import" or c.id in form
            ]
            scores = parse_ratings(self.questionnaire, [*order, *checks], form, allowed=allowed)
            now = self._now()
            last = position == len(respondent.conditions)
            quality = self._page_time(
                respondent,
                f"video{position}",
                now,
                checks={c: scores.pop(c) for c in checks},
                watched={str(position): watched} if watched is not None else None,
            )
            done = conn.execute(
                update(respondents_table)
                .where(respondents_table.c.id == respondent.id, respondents_table.c.step == position)
                .values(step=position + 1, submitted_at=now if last else None, last_seen_at=now, quality=quality)
            )
            if done.rowcount != 1:
                raise AlreadySubmitted(f"the answers about video {position} have already been submitted")
            model = respondent.conditions[position - 1]
            conn.execute(
                insert(answers_table),
                [
                    {
                        "respondent_id": respondent.id,
                        "video_position": position,
                        "statement": item_id,
                        "model": model,
                        "statement_position": index + 1,
                        "score": scores[item_id],
                        "answered_at": now,
                    }
                    for index, item_id in enumerate(order)
                ],
            )
            return self._load(conn, token)

    def copy_from(self, other: SurveyStore) -> int:
        """Copy every respondent and answer of ``other`` (a snapshot, in one transaction); returns respondents."""
        # The panel link table stays behind: the stage's copy holds no panel identifiers.
        with other._begin() as source:
            people = [dict(row) for row in source.execute(select(respondents_table)).mappings()]
            answers = [dict(row) for row in source.execute(select(answers_table)).mappings()]
        with self._begin() as conn:
            if people:
                conn.execute(insert(respondents_table), people)
            if answers:
                conn.execute(insert(answers_table), answers)
        return len(people)

    # ------------------------------------------------------------ reading

    def respondents(self, complete_only: bool = False) -> list[Respondent]:
        """Every respondent, by code."""
        query = select(respondents_table).order_by(respondents_table.c.code)
        if complete_only:
            query = query.where(respondents_table.c.submitted_at.is_not(None))
        with self._begin() as conn:
            return [_respondent(row) for row in conn.execute(query).mappings()]

    def long_table(self) -> pd.DataFrame:
        """One row per answer of every complete respondent (the analysis stage's input).

        Columns: respondent, source, knowledge, the other demographics, sequence,
        video_position, video, model, statement, subscale, statement_position,
        score, score_coded (reverse-coded where the item says so), started_at,
        answered_at, submitted_at. Rows are sorted by respondent, video position
        and statement position.
        """
        q = self.questionnaire
        extra = [d.id for d in q.demographics if d.id != q.group_by]
        query = (
            select(respondents_table, answers_table)
            .join(answers_table, answers_table.c.respondent_id == respondents_table.c.id)
            .where(respondents_table.c.submitted_at.is_not(None))
            .order_by(respondents_table.c.code, answers_table.c.video_position, answers_table.c.statement_position)
        )
        columns = [*ANSWER_KEYS, *extra, *ANSWER_COLUMNS, *ANSWER_TIMES]
        records = []
        with self._begin() as conn:
            for row in conn.execute(query).mappings():
                demographics = row["demographics"] or {}
                videos = row["videos"]
                statement, score = row["statement"], row["score"]
                records.append(
                    {
                        "respondent": row["code"],
                        "source": row["source"],
                        "knowledge": row["knowledge"],
                        **{name: demographics.get(name) for name in extra},
                        "sequence": row["sequence"],
                        "video_position": row["video_position"],
                        "video": videos[row["video_position"] - 1] if videos else None,
                        "model": row["model"],
                        "statement": row["statement"],
                        "subscale": q.subscale_of(row["statement"]),
                        "statement_position": row["statement_position"],
                        "score": row["score"],
                        # An answer to a statement the questionnaire no longer has is kept as given.
                        "score_coded": q.coded(statement, score) if statement in q.item_ids else score,
                        "started_at": row["started_at"],
                        "answered_at": row["answered_at"],
                        "submitted_at": row["submitted_at"],
                    }
                )
        return pd.DataFrame.from_records(records, columns=columns)

    def summary(self) -> pd.DataFrame:
        """Respondents per knowledge group and video sequence: complete, in progress, active and lapsed.

        ``active`` are the incomplete respondents who hold their video order now
        (last submission within the timeout), ``lapsed`` those who do not: their
        order counts as free for balancing, though they keep it (and their
        answers) if they come back. ``in_progress`` is ``active + lapsed``.
        """
        cutoff = (self.clock() - self.active_timeout).astimezone(_dt.UTC).isoformat(timespec="seconds")
        records = []
        for r in self.respondents():
            active = not r.complete and (r.last_seen_at or r.started_at) >= cutoff
            records.append(
                {
                    "knowledge": r.knowledge or "(not yet stated)",
                    "sequence": r.sequence or "-",
                    "complete": int(r.complete),
                    "in_progress": int(not r.complete),
                    "active": int(active),
                    "lapsed": int(not r.complete and not active),
                }
            )
        columns = ["knowledge", "sequence", "complete", "in_progress", "active", "lapsed"]
        frame = pd.DataFrame.from_records(records, columns=columns)
        return frame.groupby(["knowledge", "sequence"], as_index=False).sum()

    # ------------------------------------------------------------ panels and withdrawal

    def panel_link(self, token: str) -> dict[str, Any] | None:
        """The panel identifiers of the respondent holding ``token`` (None without a panel, or once forgotten)."""
        with self._begin() as conn:
            respondent = self._load(conn, token)
            row = (
                conn.execute(select(panel_links_table).where(panel_links_table.c.respondent_id == respondent.id))
                .mappings()
                .first()
            )
        return dict(row) if row is not None else None

    def forget_panel_links(self) -> int:
        """Delete every panel identifier (when the study closes): the answers are anonymous from then on."""
        with self._begin() as conn:
            return conn.execute(delete(panel_links_table)).rowcount

    def withdraw(self, code: str) -> Respondent | None:
        """Delete a respondent everywhere in the database: answers, panel link, the respondent.

        Parameters
        ----------
        code : str
            The respondent code, or the panel's participant id (Prolific's PROLIFIC_PID, SONA's id, ``pid``).

        Returns
        -------
        Respondent or None
            The respondent as they were stored, or None if nobody has that code.
        """
        with self._begin() as conn:
            row = conn.execute(select(respondents_table).where(respondents_table.c.code == code)).mappings().first()
            if row is None:
                linked = conn.execute(
                    select(panel_links_table.c.respondent_id).where(panel_links_table.c.participant == code)
                ).first()
                if linked is not None:
                    row = (
                        conn.execute(select(respondents_table).where(respondents_table.c.id == linked[0]))
                        .mappings()
                        .first()
                    )
            if row is None:
                return None
            respondent = _respondent(row)
            for table in (answers_table, panel_links_table):
                conn.execute(delete(table).where(table.c.respondent_id == respondent.id))
            conn.execute(delete(respondents_table).where(respondents_table.c.id == respondent.id))
        return respondent


_ADDED_COLUMNS = ("last_seen_at", "language", "quality")
"""Respondent columns newer than the first databases: added (empty) to a database that lacks them."""


def _add_missing_columns(conn: Connection) -> None:
    """Bring a database made by an earlier version up to the table's columns, keeping its answers.

    The added columns are nullable: an earlier respondent has no recorded activity (the
    start time stands in), language (the questionnaire's own) or quality record.
    """
    present = {column["name"] for column in inspect(conn).get_columns("respondents")}
    for name in _ADDED_COLUMNS:
        if name not in present:
            kind = respondents_table.c[name].type.compile(dialect=conn.dialect)
            conn.exec_driver_sql(f"ALTER TABLE respondents ADD COLUMN {name} {kind}")


def _respondent(row: Mapping[str, Any]) -> Respondent:
    return Respondent(
        id=row["id"],
        code=row["code"],
        source=row["source"],
        knowledge=row["knowledge"],
        sequence=row["sequence"],
        conditions=tuple(row["conditions"]) if row["conditions"] is not None else None,
        videos=tuple(row["videos"]) if row["videos"] is not None else None,
        permutations=tuple(tuple(p) for p in row["permutations"]) if row["permutations"] is not None else None,
        demographics=row["demographics"],
        step=row["step"],
        started_at=row["started_at"],
        submitted_at=row["submitted_at"],
        last_seen_at=row.get("last_seen_at"),
        language=row.get("language"),
        quality=row.get("quality"),
    )


def settle_sqlite(path: Path) -> None:
    """Switch a closed SQLite file from WAL to a rollback journal, for a finished stage output.

    A WAL database grows ``-wal`` and ``-shm`` files beside it whenever it is
    opened; a stage's outputs are hashed and must stay exactly the files it wrote.
    """
    connection = sqlite3.connect(path)
    try:
        connection.execute("PRAGMA journal_mode=DELETE")
    finally:
        connection.close()


def write_csv_atomically(frame: pd.DataFrame, path: Path) -> Path:
    """Write ``frame`` as CSV to ``path`` through a temporary file, so no half-written file remains.

    Text cells that a spreadsheet would run as formulas get a leading quote
    (:func:`~study.survey.export.neutralise_formulas`): the file is opened by people.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.partial")
    try:
        neutralise_formulas(frame).to_csv(temporary, index=False)
        temporary.replace(path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return path
