"""The response database: respondents, their assignments and their answers (SQLAlchemy Core).

SQLite by default, or any SQLAlchemy URL (:mod:`study.survey.database`).
Every submitted part of the survey (consent, demographics, the ratings of one
video) is one transaction that is committed before the caller answers, so an
answer acknowledged to a respondent survives the server being killed.

A respondent is known by a code (``W0001`` for the web, ``E01``/``N01`` for
planned respondents) and holds a secret token (only its SHA-256 is stored).
Each part can be submitted once: the respondent's ``step`` is advanced with a
compare-and-set update in the same transaction that stores the answers, so a
double click, a replayed request or a second tab is refused rather than stored
twice.

A web respondent gets their video order when they state their group, by the
rules of :mod:`study.survey.balance`. The tables are :mod:`study.survey.tables`;
the long table and summary :mod:`study.survey.answers`; the panel's
identifiers and withdrawal :mod:`study.survey.links`.

The web app, the simulator and the importer all store through
:class:`SurveyStore`: one code path, one validation.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import secrets
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any, Self

import pandas as pd
from sqlalchemy import func, insert, select, update
from sqlalchemy.engine import Connection
from sqlalchemy.exc import IntegrityError, OperationalError

from study.errors import DataError, ProtocolError
from study.survey import answers, links
from study.survey.balance import ACTIVE_TIMEOUT, AWAY_AFTER, Balance, serialise_assignments
from study.survey.counterbalance import Assignment
from study.survey.database import Database, display_url
from study.survey.instrument import Questionnaire
from study.survey.playback import KINDS, PlaybackEvent, WatchCheck, WatchRule, check_watch
from study.survey.tables import (
    Respondent,
    answers_table,
    create_tables,
    panel_links_table,
    playback_table,
    respondents_table,
    utc_stamp,
)
from study.survey.validation import parse_demographics, parse_ratings

__all__ = [
    "AlreadyParticipated",
    "AlreadySubmitted",
    "NotWatched",
    "NotYet",
    "TooManyEvents",
    "SurveyStore",
    "UnknownRespondent",
    "copy_responses",
    "web_code",
]


class UnknownRespondent(DataError):
    """No respondent holds this token."""


class AlreadySubmitted(DataError):
    """This part of the survey has been submitted before (double submission or replay)."""


class NotYet(DataError):
    """A part was submitted before the parts that come first."""


class NotWatched(DataError):
    """Ratings sent before the video's playback events show it played to its end on the server's clock."""


class TooManyEvents(DataError):
    """A video page that has posted more playback events than :data:`MAX_EVENTS_PER_PAGE`."""


class AlreadyParticipated(DataError):
    """A panel participant id that has started the survey before (one participation per id, by default)."""


_CODE_ALPHABET = "ABCDEFGHJKMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I/L: read aloud or typed without mistakes
WATCH_TOLERANCE_S = 2.0
"""How much longer than its page was open a video may be reported played: stored times are whole seconds."""
MAX_EVENTS_PER_PAGE = 500
"""Playback events one video page may store: a page that plays, pauses and seeks for an hour sends far fewer."""
_ASSIGN_ATTEMPTS = 6  # a slot taken by another process between our read and write: take the next


def web_code() -> str:
    """A random respondent code for a web respondent, ``W`` and 8 characters (40 bits).

    Random, not sequential: a code on the thanks page tells nothing about
    how many took part or which code another respondent holds.
    """
    return "W" + "".join(secrets.choice(_CODE_ALPHABET) for _ in range(8))


def _utc_now() -> _dt.datetime:
    return _dt.datetime.now(_dt.UTC)


def _hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class _OpenedStore:
    """The response database of one survey, opened: its settings, transactions and clock (see :class:`SurveyStore`).

    Takes :class:`SurveyStore`'s parameters.
    """

    def __init__(
        self,
        url: str,
        questionnaire: Questionnaire,
        conditions: Sequence[str],
        seed: int,
        videos: Mapping[str, str] | None = None,
        clock: Callable[[], _dt.datetime] | None = None,
        active_timeout: _dt.timedelta = ACTIVE_TIMEOUT,
        quotas: Mapping[str, int] | None = None,
        quota_total: int | None = None,
        panel_repeats: bool = False,
        away_after: _dt.timedelta | None = AWAY_AFTER,
    ) -> None:
        self.questionnaire = questionnaire
        self.conditions = tuple(conditions)
        self.seed = seed
        items = tuple(questionnaire.item_ids)
        self.balance = Balance(
            self.conditions, items, seed, active_timeout, dict(quotas or {}), quota_total, away_after
        )
        self.videos = dict(videos) if videos else None
        self.clock = clock or _utc_now
        self.url = url
        self.panel_repeats = panel_repeats
        # One assignment at a time inside this process; across processes the
        # unique (pool, group, slot) constraint and a retry keep slots distinct.
        self._assign_lock = threading.Lock()
        self.database = Database(url)
        try:
            with self.database.begin() as conn:
                create_tables(conn, questionnaire, self.conditions, display_url(url))
        except OperationalError as error:
            self.close()
            raise ProtocolError(f"{display_url(url)}: cannot open the response database: {error.orig}") from None
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Release the database connections."""
        self.database.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def batch(self) -> Iterator[Self]:
        """Run several submissions as one transaction: all are stored, or none (batches nest).

        Examples
        --------
        >>> with store.batch():  # doctest: +SKIP
        ...     for row in rows:
        ...         store.start("import", assignment)
        """
        with self.database.batch():
            yield self

    @contextmanager
    def clocked(self, clock: Callable[[], _dt.datetime]) -> Iterator[Self]:
        """Take the time from ``clock`` inside the block (a simulation's or an import's own), the store's after."""
        own = self.clock
        self.clock = clock
        try:
            yield self
        finally:
            self.clock = own

    def _now(self) -> str:
        return utc_stamp(self.clock())


class _WatchedStore(_OpenedStore):
    """The video pages' playback events, stamped with the server's clock (see :mod:`study.survey.playback`)."""

    def playback(self, token: str, position: int, kind: str, media_s: float) -> None:
        """Store one playback event of the video page at ``position``, stamped with the server's clock now.

        Raises
        ------
        UnknownRespondent
        NotYet
            If the page is not the respondent's due page (answered, or earlier parts missing).
        TooManyEvents
            If the page has stored :data:`MAX_EVENTS_PER_PAGE` events.
        """
        if kind not in KINDS:
            raise ValueError(f"not a playback event: {kind!r}")
        with self.database.begin() as conn:
            respondent = _load(conn, token)
            if respondent.complete or respondent.step != position:
                raise NotYet(f"video {position} is not the page due")
            page = (playback_table.c.respondent_id == respondent.id) & (playback_table.c.video_position == position)
            stored = conn.execute(select(func.count()).select_from(playback_table).where(page)).scalar_one()
            if stored >= MAX_EVENTS_PER_PAGE:
                raise TooManyEvents(f"more than {MAX_EVENTS_PER_PAGE} playback events from one video page")
            row = {"kind": kind, "media_s": media_s, "server_s": self.clock().timestamp()}
            conn.execute(insert(playback_table), [{"respondent_id": respondent.id, "video_position": position, **row}])

    def _watch_check(
        self, conn: Connection, respondent: Respondent, position: int, rule: WatchRule, media_s: float | None
    ) -> WatchCheck:
        """The page's stored events checked, the open stretch closed by the answers sent now at ``media_s``."""
        page = (playback_table.c.respondent_id == respondent.id) & (playback_table.c.video_position == position)
        rows = conn.execute(
            select(playback_table.c.kind, playback_table.c.media_s, playback_table.c.server_s)
            .where(page)
            .order_by(playback_table.c.id)
        ).all()
        events = [PlaybackEvent(kind, media, server) for kind, media, server in rows]
        if media_s is not None:
            events.append(PlaybackEvent("submit", media_s, self.clock().timestamp()))
        return check_watch(events, rule.tolerance_s, rule.duration_s)


class SurveyStore(_WatchedStore):
    """The response database of one survey: what is submitted to it and read from it.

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
    active_timeout, quotas, quota_total, away_after
        The :class:`~study.survey.balance.Balance` of web respondents (default:
        an order held 60 minutes after the last submission while the page is
        heard from every 3 minutes, no quotas).
    panel_repeats : bool
        Whether one panel participant id may start the survey more than once
        (``survey.web.panel.allow_repeats``; default: once).

    Raises
    ------
    ProtocolError
        If the URL is malformed, the database cannot be opened, or it holds
        answers to another questionnaire or other conditions.
    """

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
        AlreadyParticipated
            If the panel's participant id has started before (unless ``panel_repeats``).
        """
        token = token or secrets.token_urlsafe(24)
        row = _new_respondent(_hash_token(token), source, self._now(), language)
        if assignment is not None:
            row |= {"code": assignment.code, "pool": "planned", "balance_group": assignment.group}
            row |= {"slot": assignment.slot, **_assignment_columns(assignment, self.videos)}
        else:
            row |= {"code": web_code(), "pool": "web"}
        try:
            with self.database.begin() as conn:
                taken = select(respondents_table.c.id).where(respondents_table.c.code == row["code"])
                if assignment is not None and conn.execute(taken).first():
                    raise AlreadySubmitted(f"respondent {assignment.code} has already been stored")
                if panel is not None and not self.panel_repeats:
                    # Two starts with one id at once take turns (PostgreSQL; SQLite's BEGIN IMMEDIATE does already).
                    serialise_assignments(conn)
                    if links.participated(conn, str(panel["panel"]), str(panel["participant"])):
                        raise AlreadyParticipated("this panel participant has started the survey before")
                inserted = conn.execute(insert(respondents_table).values(**row)).inserted_primary_key
                if panel is not None:
                    assert inserted is not None  # an insert of one row has its key
                    conn.execute(insert(panel_links_table).values(respondent_id=inserted[0], **panel))
        except IntegrityError:
            raise AlreadySubmitted("this respondent has already been stored") from None
        return token

    def get(self, token: str) -> Respondent:
        """The respondent who holds ``token``.

        Raises
        ------
        UnknownRespondent
        """
        with self.database.begin() as conn:
            return _load(conn, token)

    def heartbeat(self, token: str, left: bool = False) -> None:
        """Record that the respondent's page is open now (the page's heartbeat): they hold their order.

        With ``left``, that the page has just been closed (not by sending its form): their order is
        free at once, until their next heartbeat or submission. One short update, no answers: a
        heartbeat of a complete respondent changes nothing that counts.

        Raises
        ------
        UnknownRespondent
        """
        with self.database.begin() as conn:
            done = conn.execute(
                update(respondents_table)
                .where(respondents_table.c.token_sha256 == _hash_token(token))
                .values({"left_at" if left else "alive_at": self._now()})
            )
        if done.rowcount != 1:
            raise UnknownRespondent("unknown or expired survey link")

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
        FormError, UnknownRespondent, AlreadySubmitted, QuotaFull
        """
        values = parse_demographics(self.questionnaire, form, allowed)
        for attempt in range(_ASSIGN_ATTEMPTS):
            try:
                with self._assign_lock, self.database.begin() as conn:
                    serialise_assignments(conn)
                    return self._store_demographics(conn, token, values)
            except IntegrityError:
                # Another process took the same slot between our read and write: take the next.
                if self.database.in_batch or attempt == _ASSIGN_ATTEMPTS - 1:
                    raise
        raise RuntimeError(f"no free counterbalancing slot after {_ASSIGN_ATTEMPTS} attempts")

    def _store_demographics(self, conn: Connection, token: str, values: Mapping[str, int | str | None]) -> Respondent:
        """One attempt of :meth:`submit_demographics`, in its transaction: the answers and, if due, the order."""
        group = values[self.questionnaire.group_by]
        respondent = _load(conn, token)
        if respondent.step != 0:
            raise AlreadySubmitted("the demographics have already been submitted")
        now = self._now()
        changes: dict[str, Any] = {
            "knowledge": group,
            "demographics": values,
            "step": 1,
            "last_seen_at": now,
            "quality": _page_time(respondent, "demographics", now),
        }
        if respondent.conditions is None:
            moment = self.clock()
            self.balance.check_quota(conn, moment, str(group))
            assignment = self.balance.next_assignment(conn, moment, respondent.code, str(group))
            changes |= {"balance_group": assignment.group, "slot": assignment.slot}
            changes |= _assignment_columns(assignment, self.videos)
        _advance(conn, respondent, changes, "the demographics have already been submitted")
        return _load(conn, token)

    def submit_ratings(
        self,
        token: str,
        position: int,
        form: Mapping[str, str],
        allowed: Iterable[str] = (),
        watched: float | None = None,
        rule: WatchRule | None = None,
        media_s: float | None = None,
    ) -> Respondent:
        """Validate and store the ratings of the video at ``position`` (1-based).

        The last video's ratings complete the survey: ``submitted_at`` is set in
        the same transaction. The answers to the questionnaire's attention checks
        of this video are fields of ``form`` too; they are validated like the
        statements and kept in the respondent's quality record, not among the answers.
        ``watched`` is the seconds of the video the browser played; a claim longer than the page was
        open on the server's clock (plus :data:`WATCH_TOLERANCE_S`) is stored as the page's seconds,
        the claim kept apart in the quality record (``watch_claimed``).
        With ``rule`` (the web app's), the seconds are those of the page's playback events on the
        server's clock instead (:meth:`playback`; ``media_s`` the video's position as the answers
        were sent), the claim kept apart where it differs by more than the tolerance, and with
        ``rule.to_end`` answers before the events show the video played to its end are refused.

        Raises
        ------
        FormError, UnknownRespondent, AlreadySubmitted, NotYet, NotWatched
        """
        with self.database.begin() as conn:
            respondent = _load(conn, token)
            conditions, order = _due_video(respondent, position)
            # A form tool's export has no columns for the checks (the printed forms do not show them).
            checks = [
                c.id for c in self.questionnaire.checks_of(position) if respondent.source != "import" or c.id in form
            ]
            scores = parse_ratings(self.questionnaire, [*order, *checks], form, allowed=allowed)
            now = self._now()
            last = position == len(conditions)
            # The seconds played, as the browser reports them, checked against the server's clock: no more
            # than the page was open (since the previous part was stored), give or take WATCH_TOLERANCE_S.
            claimed = None
            if rule is not None:
                check = self._watch_check(conn, respondent, position, rule, media_s)
                if rule.to_end and not check.watched_to_end(rule.tolerance_s):
                    raise NotWatched(f"video {position} has not been played to its end")
                if watched is not None and abs(watched - check.seconds) > rule.tolerance_s:
                    claimed = {str(position): watched}
                watched = check.seconds
            elif watched is not None and watched > _seconds_since(respondent, now) + WATCH_TOLERANCE_S:
                claimed, watched = {str(position): watched}, _seconds_since(respondent, now)
            quality = _page_time(
                respondent,
                f"video{position}",
                now,
                checks={c: scores.pop(c) for c in checks},
                watched={str(position): watched} if watched is not None else None,
                watch_claimed=claimed,
            )
            changes = {"step": position + 1, "submitted_at": now if last else None, "last_seen_at": now}
            refusal = f"the answers about video {position} have already been submitted"
            _advance(conn, respondent, {**changes, "quality": quality}, refusal)
            conn.execute(insert(answers_table), _answer_rows(respondent.id, position, conditions, order, scores, now))
            return _load(conn, token)

    # ------------------------------------------------------------ reading

    def respondents(self, complete_only: bool = False) -> list[Respondent]:
        """Every respondent, by code."""
        query = select(respondents_table).order_by(respondents_table.c.code)
        if complete_only:
            query = query.where(respondents_table.c.submitted_at.is_not(None))
        with self.database.begin() as conn:
            return [Respondent.from_row(row) for row in conn.execute(query).mappings()]

    def long_table(self) -> pd.DataFrame:
        """One row per answer of every complete respondent (:func:`study.survey.answers.long_table`)."""
        with self.database.begin() as conn:
            return answers.long_table(conn, self.questionnaire)

    def summary(self) -> pd.DataFrame:
        """Respondents per knowledge group and video sequence now (:func:`study.survey.answers.summary`)."""
        now = self.clock()
        return answers.summary(
            self.respondents(),
            lambda r: self.balance.holds(r.submitted_at, r.last_seen_at or r.started_at, r.alive_at, now, r.left_at),
        )

    # ------------------------------------------------------------ panels and withdrawal

    def panel_link(self, token: str) -> dict[str, Any] | None:
        """The panel identifiers of the respondent holding ``token`` (None without a panel, or once forgotten)."""
        with self.database.begin() as conn:
            return links.panel_link(conn, _load(conn, token))

    def forget_panel_links(self) -> int:
        """Delete every panel identifier (when the study closes): the answers are anonymous from then on."""
        with self.database.begin() as conn:
            forgotten = links.forget_panel_links(conn)
        if not self.database.in_batch:
            self.database.scrub()
        return forgotten

    def withdraw(self, code: str) -> list[Respondent]:
        """Delete every respondent ``code`` names (:func:`study.survey.links.withdraw`): a code or a panel id.

        The deleted rows are gone from the database's files too (:meth:`Database.scrub`), not only from its tables.
        """
        with self.database.begin() as conn:
            withdrawn = links.withdraw(conn, code)
        if withdrawn and not self.database.in_batch:
            self.database.scrub()
        return withdrawn


def _load(conn: Connection, token: str) -> Respondent:
    """The respondent who holds ``token``.

    Raises
    ------
    UnknownRespondent
    """
    row = conn.execute(select(respondents_table).where(respondents_table.c.token_sha256 == _hash_token(token)))
    found = row.mappings().first()
    if found is None:
        raise UnknownRespondent("unknown or expired survey link")
    return Respondent.from_row(found)


def _advance(conn: Connection, respondent: Respondent, changes: Mapping[str, Any], refusal: str) -> None:
    """Store ``changes`` (a new ``step`` among them) unless another request moved the respondent on first.

    A compare-and-set on the step the respondent was loaded with: of a double
    click, a replayed request or a second tab, one update finds the row.

    Raises
    ------
    AlreadySubmitted
        With ``refusal``, when the row had moved on.
    """
    done = conn.execute(
        update(respondents_table)
        .where(respondents_table.c.id == respondent.id, respondents_table.c.step == respondent.step)
        .values(**changes)
    )
    if done.rowcount != 1:
        raise AlreadySubmitted(refusal)


def _seconds_since(respondent: Respondent, now: str) -> float:
    """Seconds on the server's clock from the respondent's last stored part (or start) to ``now``."""
    since = respondent.last_seen_at or respondent.started_at
    return (_dt.datetime.fromisoformat(now) - _dt.datetime.fromisoformat(since)).total_seconds()


def _page_time(respondent: Respondent, page: str, now: str, **extra: Mapping[str, Any] | None) -> dict[str, Any]:
    """The respondent's quality record with the seconds spent on ``page`` (since the last submission)."""
    quality = {key: dict(value) for key, value in (respondent.quality or {}).items()}
    quality.setdefault("seconds", {})[page] = _seconds_since(respondent, now)
    for key, value in extra.items():
        if value:
            quality.setdefault(key, {}).update(value)
    return quality


def _new_respondent(token_sha256: str, source: str, now: str, language: str | None) -> dict[str, Any]:
    """The row of a respondent who has just given consent (their code and order to be added)."""
    return {
        "token_sha256": token_sha256,
        "source": source,
        "step": 0,
        "started_at": now,
        "last_seen_at": now,
        "language": language,
    }


def _assignment_columns(assignment: Assignment, videos: Mapping[str, str] | None) -> dict[str, Any]:
    """The respondent columns of an assignment (with each position's blinded video name, where known)."""
    return {
        "sequence": assignment.sequence,
        "conditions": list(assignment.conditions),
        "videos": [videos.get(c) for c in assignment.conditions] if videos else None,
        "permutations": [list(p) for p in assignment.permutations],
    }


def _due_video(respondent: Respondent, position: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The respondent's conditions and the statement order at ``position``, when that video is the one due.

    Raises
    ------
    NotYet, AlreadySubmitted
    """
    if respondent.conditions is None or respondent.permutations is None:
        raise NotYet("please answer the questions about yourself first")
    if not 1 <= position <= len(respondent.conditions):
        raise NotYet(f"there is no video {position}")
    if respondent.step > position:
        raise AlreadySubmitted(f"the answers about video {position} have already been submitted")
    if respondent.step < position:
        raise NotYet(f"please answer the questions about video {respondent.step} first")
    return respondent.conditions, respondent.permutations[position - 1]


def _answer_rows(
    respondent_id: int,
    position: int,
    conditions: Sequence[str],
    order: Sequence[str],
    scores: Mapping[str, int],
    now: str,
) -> list[dict[str, Any]]:
    """The ``answers`` rows of one video's ratings, statements in the order shown."""
    return [
        {
            "respondent_id": respondent_id,
            "video_position": position,
            "statement": item_id,
            "model": conditions[position - 1],
            "statement_position": index + 1,
            "score": scores[item_id],
            "answered_at": now,
        }
        for index, item_id in enumerate(order)
    ]


def copy_responses(source: SurveyStore, target: SurveyStore) -> int:
    """Copy every respondent, answer and playback event of ``source`` into ``target`` (a snapshot, in one transaction).

    The panel link table stays behind: the stage's copy holds no panel identifiers. The playback
    events come along, so the stage's database shows what the watch times rest on.

    Returns
    -------
    int
        How many respondents were copied.
    """
    tables = (respondents_table, answers_table, playback_table)  # parents first, for the foreign keys
    with source.database.begin() as conn:
        rows = [[dict(row) for row in conn.execute(select(table)).mappings()] for table in tables]
    with target.database.begin() as conn:
        for table, copied in zip(tables, rows, strict=True):
            if copied:
                conn.execute(insert(table), copied)
    people = rows[0]
    return len(people)
