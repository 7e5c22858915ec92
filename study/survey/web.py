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
from collections.abc import Mapping
from contextlib import asynccontextmanager
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, PlainTextResponse, RedirectResponse, Response
from starlette.routing import Route

from study.survey.forms import render
from study.survey.storage import AlreadySubmitted, NotYet, Respondent, SurveyStore, UnknownRespondent, display_url
from study.survey.validation import FormError
from study.robot.files import Video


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
    """
    questionnaire = store.questionnaire
    missing = [c for c in store.conditions if c not in videos]
    if missing:
        raise ValueError(f"no video for condition {missing[0]!r}")

    def page(template: str, status: int = 200, **context: Any) -> HTMLResponse:
        html = render(template, questionnaire=questionnaire, **context)
        return HTMLResponse(html, status_code=status, headers=_NO_STORE)

    def message(heading: str, text: str, status: int, link: str | None = None) -> HTMLResponse:
        return page("message.html.j2", status=status, heading=heading, message=text, link=link)

    def where(respondent: Respondent, token: str) -> str:
        part = respondent.next_part
        if part == "demographics":
            return f"/s/{token}/demographics"
        if part == "done":
            return f"/s/{token}/thanks"
        return f"/s/{token}/video/{part}"

    def redirect(url: str) -> RedirectResponse:
        return RedirectResponse(url, status_code=303, headers=_NO_STORE)

    async def form_fields(request: Request) -> dict[str, str]:
        form = await request.form(max_files=0, max_fields=_MAX_FIELDS)
        return {key: value for key, value in form.items() if isinstance(value, str)}

    async def load(token: str) -> Respondent | HTMLResponse:
        try:
            return await run_in_threadpool(store.get, token)
        except UnknownRespondent:
            return message("Survey link not found", "This survey link is not known. Please start again.", 404, "/")

    # ---------------------------------------------------------------- respondent pages

    async def consent(request: Request) -> Response:
        if request.method == "GET":
            return page("consent.html.j2", action="/start", problems=[])
        fields = await form_fields(request)
        if fields.get("consent") != "yes":
            return page("consent.html.j2", 400, action="/start",
                        problems=["Please tick the box to confirm that you agree to take part."])
        token = await run_in_threadpool(store.start, "web")
        return redirect(f"/s/{token}/demographics")

    async def resume(request: Request) -> Response:
        token = request.path_params["token"]
        respondent = await load(token)
        if isinstance(respondent, Response):
            return respondent
        return redirect(where(respondent, token))

    async def demographics(request: Request) -> Response:
        token = request.path_params["token"]
        respondent = await load(token)
        if isinstance(respondent, Response):
            return respondent
        action = f"/s/{token}/demographics"
        if request.method == "GET":
            if respondent.step != 0:
                return redirect(where(respondent, token))
            return page("demographics.html.j2", action=action, values={}, problems={})
        fields = await form_fields(request)
        try:
            stored = await run_in_threadpool(store.submit_demographics, token, fields)
        except FormError as error:
            return page("demographics.html.j2", 400, action=action, values=fields, problems=error.problems)
        except AlreadySubmitted:
            return message("Already submitted", "Your answers about yourself have already been saved.", 409,
                           where(await run_in_threadpool(store.get, token), token))
        return redirect(where(stored, token))

    async def video(request: Request) -> Response:
        token = request.path_params["token"]
        position = request.path_params["position"]
        respondent = await load(token)
        if isinstance(respondent, Response):
            return respondent
        if respondent.conditions is None:  # not assigned yet: the demographics come first
            return redirect(where(respondent, token))
        conditions = respondent.conditions
        if not 1 <= position <= len(conditions):
            return message("Not found", f"There is no video {position}.", 404, where(respondent, token))
        action = f"/s/{token}/video/{position}"
        context = {
            "action": action,
            "position": position,
            "last": position == len(conditions),
            "media": f"/s/{token}/video/{position}/media",
            "order": respondent.permutations[position - 1] if respondent.permutations else (),
        }
        if request.method == "GET":
            if respondent.step != position:
                return redirect(where(respondent, token))
            return page("video.html.j2", values={}, problems={}, missing=0, **context)
        fields = await form_fields(request)
        try:
            stored = await run_in_threadpool(store.submit_ratings, token, position, fields)
        except FormError as error:
            missing = sum(1 for text in error.problems.values() if text == _MISSING)
            only_missing = missing == len(error.problems)
            return page("video.html.j2", 400, values=fields, problems=error.problems,
                        missing=missing if only_missing else 0, **context)
        except AlreadySubmitted:
            current = await run_in_threadpool(store.get, token)
            return message("Already submitted",
                           f"Your answers about Video {position} have already been saved; they are not stored twice.",
                           409, where(current, token))
        except NotYet as error:
            return message("Not yet", str(error)[:1].upper() + str(error)[1:] + ".", 409, where(respondent, token))
        return redirect(where(stored, token))

    async def media(request: Request) -> Response:
        token = request.path_params["token"]
        position = request.path_params["position"]
        respondent = await load(token)
        if isinstance(respondent, Response):
            return respondent
        conditions = respondent.conditions or ()
        if not 1 <= position <= len(conditions):
            return PlainTextResponse("not found", status_code=404)
        # Served by position: the URL says nothing about the condition or the blinded name.
        return FileResponse(videos[conditions[position - 1]].path, media_type="video/mp4",
                            headers={"Cache-Control": "private, max-age=3600"})

    async def thanks(request: Request) -> Response:
        token = request.path_params["token"]
        respondent = await load(token)
        if isinstance(respondent, Response):
            return respondent
        if not respondent.complete:
            return redirect(where(respondent, token))
        return page("thanks.html.j2", code=respondent.code)

    # ---------------------------------------------------------------- researcher pages

    def authorised(request: Request) -> Response | None:
        header = request.headers.get("authorization", "")
        given = header[7:].strip() if header.lower().startswith("bearer ") else request.query_params.get("token")
        if not given:
            return PlainTextResponse("admin token required", status_code=401,
                                     headers={"WWW-Authenticate": 'Bearer realm="study survey"', **_NO_STORE})
        if not secrets.compare_digest(given.encode(), admin_token.encode()):
            return PlainTextResponse("wrong admin token", status_code=403, headers=_NO_STORE)
        return None

    async def admin(request: Request) -> Response:
        refused = authorised(request)
        if refused is not None:
            return refused
        summary = await run_in_threadpool(store.summary)
        token = request.query_params.get("token")
        export = "/admin/responses.csv" + (f"?token={token}" if token else "")
        return page("admin.html.j2", summary=summary.to_dict("records"), conditions=store.conditions,
                    database=display_url(store.url), export=export)

    async def export(request: Request) -> Response:
        refused = authorised(request)
        if refused is not None:
            return refused
        frame = await run_in_threadpool(store.long_table)
        return Response(frame.to_csv(index=False), media_type="text/csv",
                        headers={"Content-Disposition": 'attachment; filename="responses.csv"', **_NO_STORE})

    async def health(request: Request) -> Response:
        return PlainTextResponse("ok")

    @asynccontextmanager
    async def lifespan(app: Starlette):  # type: ignore[no-untyped-def]
        try:
            yield
        finally:
            store.close()

    routes = [
        Route("/", consent, methods=["GET"]),
        Route("/start", consent, methods=["POST"]),
        Route("/s/{token}", resume, methods=["GET"]),
        Route("/s/{token}/demographics", demographics, methods=["GET", "POST"]),
        Route("/s/{token}/video/{position:int}", video, methods=["GET", "POST"]),
        Route("/s/{token}/video/{position:int}/media", media, methods=["GET"]),
        Route("/s/{token}/thanks", thanks, methods=["GET"]),
        Route("/admin", admin, methods=["GET"]),
        Route("/admin/responses.csv", export, methods=["GET"]),
        Route("/healthz", health, methods=["GET"]),
    ]
    return Starlette(routes=routes, lifespan=lifespan)
