"""The report in a real browser: Debian's chromium, headless, opening the folder from disk."""

from __future__ import annotations

import shutil

import pytest

pytestmark = pytest.mark.browser

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]


@pytest.fixture
def page():
    playwright_api = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.fail("Debian's chromium is not installed (scripts/setup.sh installs it)")
    with playwright_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, headless=True, args=ARGS)
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        requests = []
        context.on("request", lambda request: requests.append(request.url))
        page = context.new_page()
        page.requests = requests
        yield page
        browser.close()


def test_the_page_shows_tables_plots_and_a_playing_video(built, page, tmp_path):
    _, index = built
    page.goto(index.as_uri())
    page.wait_for_load_state("load")
    # only files of the report folder were fetched: nothing from the network
    assert page.requests and all(url.startswith(index.parent.as_uri()) for url in page.requests)
    # the tables: Table 2 with its ten statements, visible
    table2 = page.locator("table.table2").first
    assert table2.is_visible()
    assert table2.locator("tbody tr").count() == 10
    assert page.locator("table").count() >= 20
    assert "Statement 10" in table2.inner_text()
    # every image (the plots and the train figures) decoded
    sizes = page.eval_on_selector_all("img", "imgs => imgs.map(i => [i.complete, i.naturalWidth])")
    assert len(sizes) >= 6 and all(complete and width > 0 for complete, width in sizes)
    # the videos: the first one plays
    video = page.locator("video").first
    video.scroll_into_view_if_needed()
    page.evaluate("document.querySelector('video').play()")
    page.wait_for_function("document.querySelector('video').currentTime > 0.5", timeout=10_000)
    state = page.evaluate(
        "(() => { const v = document.querySelector('video');"
        " return [v.readyState, v.currentTime, v.duration, v.error && v.error.message]; })()"
    )
    ready, current, duration, error = state
    # the page lists the conditions in order: first the screen-trained model's video, 60 frames at 24 fps
    assert page.locator("video").first.get_attribute("data-condition") == "screen"
    assert error is None and ready >= 2 and current > 0.5 and duration == pytest.approx(2.5, abs=0.05)
    assert page.locator("video").count() == 2
    # a screenshot of the whole page, kept with the test's files
    shot = tmp_path / "report.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 50_000
    page.locator("#analysis").screenshot(path=str(tmp_path / "analysis.png"))
    page.locator("#robot").screenshot(path=str(tmp_path / "robot.png"))
