"""The survey web app (``study serve``): consent, demographics, each video with its statements, thanks.

A Starlette app; pages are jinja2 templates, storage is :class:`SurveyStore`.
Each respondent's pages live under ``/s/<token>/``; the token is the only
thing that names them, it is random, and the database keeps only its hash.
Every field is validated on the server; a part that has been stored before is
refused with 409 (double click, back button, replay). Answers are committed
before the next page is sent, so whatever was acknowledged survives a killed
server.

A new respondent gets the next counterbalanced video order of their knowledge
group when they submit the demographics page (the group is known only then),
so AB and BA alternate within each group.

Researcher pages under ``/admin`` need the admin token (``Authorization:
Bearer <token>`` or ``?token=``): 401 without one, 403 with a wrong one.
"""

from __future__ import annotations

import secrets
from collections.abc import AsyncIterator, Mapping
from contextlib import asynccontextmanager
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, PlainTextResponse, RedirectResponse, Response
from starlette.routing import Route

from study.robot.files import Video
from study.survey.forms import render
from study.survey.instrument import Questionnaire
from study.survey.storage import AlreadySubmitted, NotYet, Respondent, SurveyStore, UnknownRespondent, display_url
from study.survey.validation import FormError

_NO_STORE = {
    # Back/forward must fetch again (and be sent on to the current part) rather than
    # show a stale form that invites a second submission; the token must not leak.
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
}
_MISSING = "please choose an answer"
_MAX_FIELDS = 200


def create_app(store: SurveyStore, videos: Mapping[str, Video], admin_token: str) -> Starlette:
    """The survey app over ``store``.

    Parameters
    ----------
    store : SurveyStore
        The response database (closed when the app shuts down).
    videos : mapping of str to Video
        The video of each condition (from the robot stage's ``blinding.json``).
    admin_token : str
        What the researcher pages require.

    Returns
    -------
    starlette.applications.Starlette

    Raises
    ------
    ValueError
        If a condition of the store has no video.
    """
    missing = [c for c in store.conditions if c not in videos]
    if missing:
        raise ValueError(f"no video for condition {missing[0]!r}")
    respondent = RespondentPages(store, videos)
    researcher = ResearcherPages(store, admin_token)

    @asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        try:
            yield
        finally:
            store.close()

    routes = [
        Route("/", respondent.consent, methods=["GET"]),
        Route("/start", respondent.consent, methods=["POST"]),
        Route("/s/{token}", respondent.resume, methods=["GET"]),
        Route("/s/{token}/demographics", respondent.demographics, methods=["GET", "POST"]),
        Route("/s/{token}/video/{position:int}", respondent.video, methods=["GET", "POST"]),
        Route("/s/{token}/video/{position:int}/media", respondent.media, methods=["GET"]),
        Route("/s/{token}/thanks", respondent.thanks, methods=["GET"]),
        Route("/admin", researcher.overview, methods=["GET"]),
        Route("/admin/responses.csv", researcher.export, methods=["GET"]),
        Route("/healthz", health, methods=["GET"]),
    ]
    return Starlette(routes=routes, lifespan=lifespan)


# ---------------------------------------------------------------- what every page shares


def page(questionnaire: Questionnaire, template: str, status: int = 200, **context: Any) -> HTMLResponse:
    """One of the survey's templates as a response that no cache or referrer keeps."""
    html = render(template, questionnaire=questionnaire, **context)
    return HTMLResponse(html, status_code=status, headers=_NO_STORE)


def redirect(url: str) -> RedirectResponse:
    """See other (303): after a POST, the browser fetches the next page with GET."""
    return RedirectResponse(url, status_code=303, headers=_NO_STORE)


def next_page(respondent: Respondent, token: str) -> str:
    """The URL of the part the respondent is due to answer (or the thanks page when done)."""
    part = respondent.next_part
    if part == "demographics":
        return f"/s/{token}/demographics"
    if part == "done":
        return f"/s/{token}/thanks"
    return f"/s/{token}/video/{part}"


async def form_fields(request: Request) -> dict[str, str]:
    """The submitted form's text fields (no files; at most :data:`_MAX_FIELDS` fields)."""
    form = await request.form(max_files=0, max_fields=_MAX_FIELDS)
    return {key: value for key, value in form.items() if isinstance(value, str)}


async def health(request: Request) -> Response:
    """``/healthz``: the server is up (for a process manager or a test waiting for it)."""
    return PlainTextResponse("ok")


# ---------------------------------------------------------------- respondent pages


class RespondentPages:
    """The pages a respondent goes through: consent, demographics, each video with its statements, thanks.

    Each handler takes the respondent's token from the URL and sends them on
    to the part they are due when they ask for another one.
    """

    def __init__(self, store: SurveyStore, videos: Mapping[str, Video]) -> None:
        self.store = store
        self.videos = videos

    def page(self, template: str, status: int = 200, **context: Any) -> HTMLResponse:
        """A template of the store's questionnaire."""
        return page(self.store.questionnaire, template, status, **context)

    def message(self, heading: str, text: str, status: int, link: str | None = None) -> HTMLResponse:
        """A page with one message and, where there is one, a link back into the survey."""
        return self.page("message.html.j2", status=status, heading=heading, message=text, link=link)

    async def load(self, token: str) -> Respondent | HTMLResponse:
        """The respondent the token names, or the 404 page when none does."""
        try:
            return await run_in_threadpool(self.store.get, token)
        except UnknownRespondent:
            return self.message("Survey link not found", "This survey link is not known. Please start again.", 404, "/")

    async def consent(self, request: Request) -> Response:
        """``GET /``: the consent page; ``POST /start``: a new respondent once they agree."""
        if request.method == "GET":
            return self.page("consent.html.j2", action="/start", problems=[])
        fields = await form_fields(request)
        if fields.get("consent") != "yes":
            return self.page(
                "consent.html.j2",
                400,
                action="/start",
                problems=["Please tick the box to confirm that you agree to take part."],
            )
        token = await run_in_threadpool(self.store.start, "web")
        return redirect(f"/s/{token}/demographics")

    async def resume(self, request: Request) -> Response:
        """``GET /s/<token>``: the respondent's own link, sent on to the part they are due."""
        token = request.path_params["token"]
        respondent = await self.load(token)
        if isinstance(respondent, Response):
            return respondent
        return redirect(next_page(respondent, token))

    async def demographics(self, request: Request) -> Response:
        """``/s/<token>/demographics``: the questions about the respondent, which assign their video order."""
        token = request.path_params["token"]
        respondent = await self.load(token)
        if isinstance(respondent, Response):
            return respondent
        action = f"/s/{token}/demographics"
        if request.method == "GET":
            if respondent.step != 0:
                return redirect(next_page(respondent, token))
            return self.page("demographics.html.j2", action=action, values={}, problems={})
        fields = await form_fields(request)
        try:
            stored = await run_in_threadpool(self.store.submit_demographics, token, fields)
        except FormError as error:
            return self.page("demographics.html.j2", 400, action=action, values=fields, problems=error.problems)
        except AlreadySubmitted:
            current = await run_in_threadpool(self.store.get, token)
            return self.message(
                "Already submitted",
                "Your answers about yourself have already been saved.",
                409,
                next_page(current, token),
            )
        return redirect(next_page(stored, token))

    async def video(self, request: Request) -> Response:
        """``/s/<token>/video/<position>``: one video (by position only) and its statements in their order."""
        token = request.path_params["token"]
        position = request.path_params["position"]
        respondent = await self.load(token)
        if isinstance(respondent, Response):
            return respondent
        if respondent.conditions is None:  # not assigned yet: the demographics come first
            return redirect(next_page(respondent, token))
        if not 1 <= position <= len(respondent.conditions):
            return self.message("Not found", f"There is no video {position}.", 404, next_page(respondent, token))
        context = {
            "action": f"/s/{token}/video/{position}",
            "position": position,
            "last": position == len(respondent.conditions),
            "media": f"/s/{token}/video/{position}/media",
            "order": respondent.permutations[position - 1] if respondent.permutations else (),
        }
        if request.method == "GET":
            if respondent.step != position:
                return redirect(next_page(respondent, token))
            return self.page("video.html.j2", values={}, problems={}, missing=0, **context)
        return await self._submit_ratings(request, respondent, token, position, context)

    async def _submit_ratings(
        self, request: Request, respondent: Respondent, token: str, position: int, context: dict[str, Any]
    ) -> Response:
        """Store one video's ratings, or show the page again with what is wrong, or refuse a replay."""
        fields = await form_fields(request)
        try:
            stored = await run_in_threadpool(self.store.submit_ratings, token, position, fields)
        except FormError as error:
            # Only unanswered statements: the page says how many, beside each one.
            missing = sum(1 for text in error.problems.values() if text == _MISSING)
            only_missing = missing == len(error.problems)
            return self.page(
                "video.html.j2",
                400,
                values=fields,
                problems=error.problems,
                missing=missing if only_missing else 0,
                **context,
            )
        except AlreadySubmitted:
            current = await run_in_threadpool(self.store.get, token)
            return self.message(
                "Already submitted",
                f"Your answers about Video {position} have already been saved; they are not stored twice.",
                409,
                next_page(current, token),
            )
        except NotYet as error:
            text = str(error)[:1].upper() + str(error)[1:] + "."
            return self.message("Not yet", text, 409, next_page(respondent, token))
        return redirect(next_page(stored, token))

    async def media(self, request: Request) -> Response:
        """``/s/<token>/video/<position>/media``: the video file the respondent sees at that position."""
        token = request.path_params["token"]
        position = request.path_params["position"]
        respondent = await self.load(token)
        if isinstance(respondent, Response):
            return respondent
        conditions = respondent.conditions or ()
        if not 1 <= position <= len(conditions):
            return PlainTextResponse("not found", status_code=404)
        # Served by position: the URL says nothing about the condition or the blinded name.
        return FileResponse(
            self.videos[conditions[position - 1]].path,
            media_type="video/mp4",
            headers={"Cache-Control": "private, max-age=3600"},
        )

    async def thanks(self, request: Request) -> Response:
        """``/s/<token>/thanks``: the closing page with the respondent's code, once every part is stored."""
        token = request.path_params["token"]
        respondent = await self.load(token)
        if isinstance(respondent, Response):
            return respondent
        if not respondent.complete:
            return redirect(next_page(respondent, token))
        return self.page("thanks.html.j2", code=respondent.code)


# ---------------------------------------------------------------- researcher pages


class ResearcherPages:
    """The pages under ``/admin``: the overview of respondents and the long export, behind the admin token."""

    def __init__(self, store: SurveyStore, admin_token: str) -> None:
        self.store = store
        self.admin_token = admin_token

    def refused(self, request: Request) -> Response | None:
        """401 without a token (header ``Authorization: Bearer`` or ``?token=``), 403 with a wrong one, else None."""
        header = request.headers.get("authorization", "")
        given = header[7:].strip() if header.lower().startswith("bearer ") else request.query_params.get("token")
        if not given:
            return PlainTextResponse(
                "admin token required",
                status_code=401,
                headers={"WWW-Authenticate": 'Bearer realm="study survey"', **_NO_STORE},
            )
        # Compared in constant time: the response time tells nothing about how much of a guess was right.
        if not secrets.compare_digest(given.encode(), self.admin_token.encode()):
            return PlainTextResponse("wrong admin token", status_code=403, headers=_NO_STORE)
        return None

    async def overview(self, request: Request) -> Response:
        """``/admin``: respondents per group, sequence and progress, and where the database is."""
        refused = self.refused(request)
        if refused is not None:
            return refused
        summary = await run_in_threadpool(self.store.summary)
        token = request.query_params.get("token")
        export = "/admin/responses.csv" + (f"?token={token}" if token else "")
        return page(
            self.store.questionnaire,
            "admin.html.j2",
            summary=summary.to_dict("records"),
            conditions=self.store.conditions,
            database=display_url(self.store.url),
            export=export,
        )

    async def export(self, request: Request) -> Response:
        """``/admin/responses.csv``: the long table of every complete respondent's answers, as a download."""
        refused = self.refused(request)
        if refused is not None:
            return refused
        frame = await run_in_threadpool(self.store.long_table)
        return Response(
            frame.to_csv(index=False),
            media_type="text/csv",
            headers={"Content-Disposition": 'attachment; filename="responses.csv"', **_NO_STORE},
        )
