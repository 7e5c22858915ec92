"""A respondent completes the survey in a real browser (Debian's chromium through Playwright)."""

from __future__ import annotations

import json
import re
import sqlite3
import time
from contextlib import closing
from pathlib import Path

import playwright.sync_api as playwright_sync
import pytest
from _survey_servers import chromium, serve_in_thread

pytestmark = pytest.mark.browser

ADMIN = "browser-admin-token"


@pytest.fixture
def server(protocol):
    """``study serve``'s app under uvicorn on 127.0.0.1 and a free port, in a thread."""
    from study.commands.survey import build_app

    yield from serve_in_thread(build_app(protocol, ADMIN))


@pytest.fixture
def page():
    # Autoplay without a gesture: the tests play each video to its end before rating it.
    with chromium("--autoplay-policy=no-user-gesture-required") as browser:
        yield browser.new_page()


def watch(page):
    """Play the page's video to its end: the statements are enabled then (survey.web.watch_to_end)."""
    # Playwright counts the controls inside a disabled fieldset as disabled, not the fieldset itself.
    first = page.locator("#answers input[type=radio]").first
    assert first.is_disabled() and page.locator("#watch-first").is_visible()
    page.evaluate("document.querySelector('video').play()")
    # Polled through the locator: a predicate string would be an eval, which the page's CSP forbids.
    playwright_sync.expect(first).to_be_enabled(timeout=20_000)
    assert page.locator("#watch-first").is_hidden()


def wait_until(page, expression, timeout_s=10.0):
    """Poll a JavaScript expression from Python until it is true.

    ``page.wait_for_function`` evaluates its predicate with ``eval`` inside the page whenever the first
    check is false, which the survey's Content-Security-Policy (rightly) forbids; ``page.evaluate``
    runs through the DevTools protocol, outside the page's policy.
    """
    deadline = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        assert time.monotonic() < deadline, f"not true after {timeout_s:g} s: {expression}"
        time.sleep(0.05)


def answer_all(page, score, skip=0):
    rows = page.locator("table.ratings tbody tr")
    for index in range(rows.count() - skip):
        rows.nth(index).locator(f'input[type=radio][value="{score}"]').check()


def start_as_expert(page, server, age: str) -> None:
    """Consent, then the demographics of a woman of ``age`` with robotics experience, sent."""
    page.goto(server + "/")
    page.get_by_label("I have read this and agree").check()
    page.get_by_role("button", name="Start").click()
    page.get_by_label("Your age (years)").fill(age)
    page.get_by_label("Female").check()
    page.get_by_label("I have experience with robotics").check()
    page.get_by_role("button", name="Continue").click()


def test_a_respondent_completes_the_survey(server, page, protocol, videos_dir):
    expect = playwright_sync.expect
    page.goto(server + "/")
    page.get_by_role("button", name="Start").click()
    expect(page.locator("#errors")).to_contain_text("Please tick the box")
    page.get_by_label("I have read this and agree").check()
    page.get_by_role("button", name="Start").click()

    expect(page.get_by_role("heading", name="About you")).to_be_visible()
    token = page.url.split("/")[4]
    page.get_by_label("Your age (years)").fill("29")
    page.get_by_label("Female").check()
    page.get_by_label("I have experience with robotics").check()
    page.get_by_role("button", name="Continue").click()

    expect(page.get_by_role("heading", name="Video 1")).to_be_visible()
    # The video plays from the robot stage's file: its metadata loads in the browser.
    wait_until(page, "document.querySelector('video').readyState >= 1")
    assert page.evaluate("document.querySelector('video').duration") > 0.5
    watch(page)
    answer_all(page, 4, skip=2)  # an incomplete form
    page.get_by_role("button", name="Continue").click()
    expect(page.locator("#errors")).to_be_visible()
    expect(page.locator("#errors")).to_contain_text("2 of 10 are missing")
    assert page.locator("input[type=radio]:checked").count() == 8  # nothing answered is lost
    answer_all(page, 4)
    page.get_by_role("button", name="Continue").click()

    expect(page.get_by_role("heading", name="Video 2")).to_be_visible()
    watch(page)
    answer_all(page, 2)
    page.get_by_role("button", name="Finish").click()
    expect(page.locator("#thanks")).to_contain_text("Your answers have been saved")

    # The row is in the database, and each video position maps to the model whose file was shown.
    database = Path(protocol.run_dir) / "survey.sqlite"
    with closing(sqlite3.connect(database)) as db:
        ((rid, code, knowledge, age_json),) = db.execute(
            "select id, code, knowledge, demographics from respondents where submitted_at is not null"
        ).fetchall()
        answers = db.execute(
            "select video_position, model, score from answers where respondent_id = ?", (rid,)
        ).fetchall()
    assert re.fullmatch("W[A-Z2-9]{8}", code) and knowledge == "expert" and '"age": 29' in age_json
    assert len(answers) == 20
    by_position = {position: model for position, model, _ in answers}
    assert {position: {s for p, _, s in answers if p == position} for position in (1, 2)} == {1: {4}, 2: {2}}
    blinding = {"screen": videos_dir / "videos" / "q7b2.mp4", "vr": videos_dir / "videos" / "k3f9.mp4"}
    for position in (1, 2):
        shown = page.request.get(f"{server}/s/{token}/video/{position}/media").body()
        assert shown == blinding[by_position[position]].read_bytes()
    # The first expert gets the first design row: the screen-trained video first.
    assert by_position == {1: "screen", 2: "vr"}

    # A second submission with the same token is refused and changes nothing.
    replay = page.request.post(
        f"{server}/s/{token}/video/2", form={f"s{i}": "5" for i in range(1, 11)}, max_redirects=0
    )
    assert replay.status == 409
    page.go_back()  # the browser's own resubmission path lands on the current part, not a fresh form
    expect(page.locator("#thanks")).to_be_visible()
    with closing(sqlite3.connect(database)) as db:
        assert db.execute("select count(*), sum(score) from answers").fetchone() == (20, 60)

    # The researcher export needs the admin token.
    assert page.request.get(f"{server}/admin/responses.csv").status == 401
    assert page.request.get(f"{server}/admin/responses.csv", headers={"Authorization": "Bearer x"}).status == 403
    export = page.request.get(f"{server}/admin/responses.csv", headers={"Authorization": f"Bearer {ADMIN}"})
    assert export.status == 200 and len(export.text().strip().splitlines()) == 21


def test_a_respondent_completes_the_persian_survey_right_to_left(server, page, protocol):
    from study.survey import load_questionnaire
    from study.survey.i18n import load_translations

    from _survey_data import QUESTIONNAIRE

    persian = load_translations(QUESTIONNAIRE, load_questionnaire(QUESTIONNAIRE))["fa"]
    expect = playwright_sync.expect
    page.goto(server + "/?lang=fa")
    assert page.evaluate("[document.documentElement.lang, document.documentElement.dir]") == ["fa", "rtl"]
    assert page.evaluate("getComputedStyle(document.body).direction") == "rtl"
    page.get_by_label(persian.ui["agree"]).check()
    page.get_by_role("button", name=persian.ui["start"]).click()

    expect(page.get_by_role("heading", name=persian.ui["about_you"])).to_be_visible()
    assert page.evaluate("document.documentElement.dir") == "rtl"
    page.get_by_label(persian.demographics["age"].label).fill("31")
    page.get_by_label(persian.demographics["gender"].options["female"]).check()
    page.get_by_label(persian.demographics["familiarity"].options["novice"]).check()
    page.get_by_role("button", name=persian.ui["continue"]).click()

    shown = {}
    for position, score in ((1, 5), (2, 3)):
        expect(page.get_by_role("heading", name=persian.ui["video"].format(n=position))).to_be_visible()
        assert page.evaluate("document.documentElement.dir") == "rtl"
        watch(page)
        rows = page.locator("table.ratings tbody tr")
        # Each row is the Persian text of the statement whose id the answer is stored under.
        names = [rows.nth(i).locator("input[type=radio]").first.get_attribute("name") for i in range(rows.count())]
        texts = [rows.nth(i).locator("td.statement").inner_text().strip() for i in range(rows.count())]
        assert texts == [persian.items[name] for name in names]
        # Right to left: the statement column lies right of the answers.
        statement = rows.first.locator("td.statement").bounding_box()
        answer = rows.first.locator("td.point").first.bounding_box()
        assert statement["x"] > answer["x"]
        shown[position] = names
        answer_all(page, score)
        button = persian.ui["finish"] if position == 2 else persian.ui["continue"]
        page.get_by_role("button", name=button).click()
    expect(page.locator("#thanks")).to_contain_text(persian.thanks.split("!")[0])

    database = Path(protocol.run_dir) / "survey.sqlite"
    with closing(sqlite3.connect(database)) as db:
        ((rid, language, quality),) = db.execute(
            "select id, language, quality from respondents where submitted_at is not null"
        ).fetchall()
        answers = db.execute(
            "select video_position, statement, statement_position, score from answers where respondent_id = ?"
            " order by video_position, statement_position",
            (rid,),
        ).fetchall()
    # The same statements (ids), in the order shown, as an English respondent's.
    assert language == "fa"
    ids = [f"s{i}" for i in range(1, 11)]
    for position, score in ((1, 5), (2, 3)):
        stored = [(s, k) for p, s, _, k in answers if p == position]
        assert [s for s, _ in stored] == shown[position] and sorted(shown[position]) == sorted(ids)
        assert {k for _, k in stored} == {score}
    # The seconds of each video the browser played (the test videos last one second).
    watched = json.loads(quality)["watched"]
    assert set(watched) == {"1", "2"} and all(0.5 <= float(v) <= 2.0 for v in watched.values())


def test_the_open_video_page_beats_and_says_when_it_is_closed(server, page, protocol):
    # The heartbeat's fetch and the closing beacon pass the page's Content-Security-Policy (connect-src 'self')
    # and the origin check; sending the form is no departure.
    database = Path(protocol.run_dir) / "survey.sqlite"

    def times():
        with closing(sqlite3.connect(database)) as db:
            return db.execute("select alive_at, left_at from respondents").fetchone()

    start_as_expert(page, server, "29")
    playwright_sync.expect(page.get_by_role("heading", name="Video 1")).to_be_visible()
    deadline = time.monotonic() + 10
    while times()[0] is None:
        assert time.monotonic() < deadline, "no heartbeat"
        time.sleep(0.05)
    watch(page)
    answer_all(page, 3)
    page.get_by_role("button", name="Continue").click()
    playwright_sync.expect(page.get_by_role("heading", name="Video 2")).to_be_visible()
    assert times()[1] is None  # the form sent: no goodbye
    page.goto("about:blank")  # the respondent leaves
    deadline = time.monotonic() + 10
    while times()[1] is None:
        assert time.monotonic() < deadline, "no closing signal"
        time.sleep(0.05)


def test_the_pages_playback_events_give_the_servers_watch_time(tmp_path, videos_dir, page):
    """A real page's events are stored; the server's seconds are the real playing time, within the tolerance."""
    from study.commands.survey import build_app
    from study.protocol import load_protocol

    from _survey_data import write_protocol

    # A tolerance below the videos' lengths (1 s and 1.5 s): the server's end check is a real one.
    tolerance = 0.3
    protocol = load_protocol(
        write_protocol(tmp_path, survey=f"web: {{watch_tolerance_s: {tolerance}}}\n", robot_dir=videos_dir)
    )
    for server in serve_in_thread(build_app(protocol, ADMIN)):
        start_as_expert(page, server, "33")
        playing = []
        for position, button in ((1, "Continue"), (2, "Finish")):
            playwright_sync.expect(page.get_by_role("heading", name=f"Video {position}")).to_be_visible()
            # The real playing time on the browser's clock (listeners added through DevTools, outside the CSP).
            page.evaluate(
                "window.__t = {}; var v = document.querySelector('video');"
                "v.addEventListener('playing', function () {"
                "  window.__t.playing = window.__t.playing || performance.now(); });"
                "v.addEventListener('ended', function () { window.__t.ended = performance.now(); });"
            )
            watch(page)
            wait_until(page, "window.__t.ended !== undefined")
            playing.append(page.evaluate("(window.__t.ended - window.__t.playing) / 1000"))
            answer_all(page, 3)
            page.get_by_role("button", name=button).click()
        playwright_sync.expect(page.locator("#thanks")).to_contain_text("Your answers have been saved")
    with closing(sqlite3.connect(Path(protocol.run_dir) / "survey.sqlite")) as db:
        ((quality,),) = db.execute("select quality from respondents").fetchall()
        kinds = db.execute("select video_position, kind from playback_events order by id").fetchall()
    for position in (1, 2):
        stored = [kind for p, kind in kinds if p == position]
        # At the end a video fires pause, then ended (HTML's "reaches the end" steps); the page sends each
        # in its own request, so under load they may arrive in either order.
        assert stored[0] in ("play", "playing") and "ended" in stored, stored
        assert set(stored[stored.index("ended") :]) <= {"ended", "pause"}, stored
    watched = json.loads(quality)["watched"]
    for position, real in zip((1, 2), playing, strict=True):
        assert abs(watched[str(position)] - real) <= tolerance, (watched, playing)
