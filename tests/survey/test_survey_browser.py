"""A respondent completes the survey in a real browser (Debian's chromium through Playwright)."""

from __future__ import annotations

import re
import shutil
import socket
import sqlite3
import threading
import time
from contextlib import closing
from pathlib import Path

import playwright.sync_api as playwright_sync
import pytest

pytestmark = pytest.mark.browser

ADMIN = "browser-admin-token"


@pytest.fixture
def server(protocol):
    """``study serve``'s app under uvicorn on 127.0.0.1 and a free port, in a thread."""
    import uvicorn

    from study.commands.survey import build_app

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    instance = uvicorn.Server(uvicorn.Config(build_app(protocol, ADMIN), log_level="warning"))
    thread = threading.Thread(target=instance.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not instance.started:
        assert time.monotonic() < deadline and thread.is_alive(), "server did not start"
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    instance.should_exit = True
    thread.join(10)
    sock.close()


@pytest.fixture
def page():
    executable = shutil.which("chromium")
    if executable is None:
        pytest.fail("Debian's chromium is needed for the browser tests (apt-get install chromium)")
    with playwright_sync.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=executable,
            headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        try:
            yield browser.new_page()
        finally:
            browser.close()


def answer_all(page, score, skip=0):
    rows = page.locator("table.ratings tbody tr")
    for index in range(rows.count() - skip):
        rows.nth(index).locator(f'input[type=radio][value="{score}"]').check()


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
    page.wait_for_function("document.querySelector('video').readyState >= 1", timeout=10_000)
    assert page.evaluate("document.querySelector('video').duration") > 0.5
    answer_all(page, 4, skip=2)  # an incomplete form
    page.get_by_role("button", name="Continue").click()
    expect(page.locator("#errors")).to_be_visible()
    expect(page.locator("#errors")).to_contain_text("2 of 10 are missing")
    assert page.locator("input[type=radio]:checked").count() == 8  # nothing answered is lost
    answer_all(page, 4)
    page.get_by_role("button", name="Continue").click()

    expect(page.get_by_role("heading", name="Video 2")).to_be_visible()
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
