"""Servers for the survey tests and benchmarks (import as ``_survey_servers``).

A free port; ``study serve`` in a process of its own (so that SIGKILL takes
it whole) and the wait for its ``/healthz``; an app under uvicorn in a
thread; respondents submitting their demographics at once, one store each;
and Debian's chromium through Playwright.
"""

from __future__ import annotations

import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn

from _survey_data import ROOT, played


def free_port() -> int:
    """A TCP port on 127.0.0.1 that no one listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_serve(protocol: Path, port: int, env: Mapping[str, str] | None = None) -> subprocess.Popen:
    """``study serve PROTOCOL --port PORT`` (:func:`study.commands.survey.serve`) in its own process group."""
    code = (
        "import sys; from study.protocol import load_protocol; from study.commands.survey import serve; "
        f"serve(load_protocol(sys.argv[1]), '127.0.0.1', {port})"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code, str(protocol)],
        cwd=ROOT,
        env=None if env is None else dict(env),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def wait_until_healthy(base: str, process: subprocess.Popen, timeout_s: float) -> None:
    """Return once ``base/healthz`` answers 200; raise if ``process`` exits or ``timeout_s`` passes first."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            if httpx.get(f"{base}/healthz", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            pass
        if process.poll() is not None:
            raise RuntimeError("the survey server exited")
        if time.monotonic() > deadline:
            raise RuntimeError("the survey server did not start")
        time.sleep(0.05)


@contextmanager
def _running(server: uvicorn.Server, sock: socket.socket) -> Iterator[None]:
    """``server`` serving on ``sock`` in a thread, from when it has started to when it has stopped."""
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "server did not start"
        time.sleep(0.05)
    try:
        yield
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()


def _bound() -> socket.socket:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    return sock


def serve_in_thread(app: Any) -> Iterator[str]:
    """Run ``app`` under uvicorn on 127.0.0.1 and a free port, in a thread; yields its URL (for a fixture)."""
    sock = _bound()
    with _running(uvicorn.Server(uvicorn.Config(app, log_level="warning")), sock):
        yield f"http://127.0.0.1:{sock.getsockname()[1]}"


@contextmanager
def survey_server(protocol: Any, token: str) -> Iterator[tuple[int, uvicorn.Config]]:
    """``study serve``'s app and :mod:`study.survey.server`'s settings, under uvicorn in a thread: (port, config)."""
    from study.commands.survey import build_app, server_limits
    from study.survey.server import uvicorn_config

    sock = _bound()
    port = sock.getsockname()[1]
    config = uvicorn_config(build_app(protocol, token), "127.0.0.1", port, server_limits(protocol), log_config=None)
    with _running(uvicorn.Server(config), sock):
        yield port, config


def complete_over_http(
    client: Any, demographics: Mapping[str, str], score: str, second: str | None = None, end_s: float = 1.5
) -> str:
    """One respondent through the whole survey over HTTP; returns their token.

    ``client`` is an httpx client or Starlette's test client at the app: consent,
    the ``demographics``, then both videos (played to ``end_s``) with every statement rated
    ``score`` (the second video's ``second``, where given), each answered with a redirect, the
    last one to the thanks page.
    """
    start = client.post("/start", data={"consent": "yes"})
    assert start.status_code == 303
    token = start.headers["location"].split("/")[2]
    assert client.post(f"/s/{token}/demographics", data=dict(demographics)).status_code == 303
    for position in (1, 2):
        page = client.get(f"/s/{token}/video/{position}").text
        names = list(dict.fromkeys(re.findall(r'type="radio" name="([^"]+)"', page)))
        played(client, token, position, end_s)
        rating = score if position == 1 or second is None else second
        answer = client.post(f"/s/{token}/video/{position}", data=dict.fromkeys(names, rating))
        assert answer.status_code == 303
    assert answer.headers["location"] == f"/s/{token}/thanks"
    return token


def at_once(submit: Callable[[str], Any], tokens: list[str]) -> dict[str, Any]:
    """``submit(token)`` for every token in a thread of its own, all at once; their results by token.

    Each call opens its own store, as separate server processes would: only
    the database serialises them.
    """
    results: dict[str, Any] = {}

    def run(token: str) -> None:
        results[token] = submit(token)

    threads = [threading.Thread(target=run, args=(t,)) for t in tokens]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return results


@contextmanager
def chromium(*args: str) -> Iterator[Any]:
    """Debian's chromium, headless, through Playwright (its browser); ``args`` are further switches."""
    import playwright.sync_api as playwright_sync  # the browser tests' own dependency, not the benchmark's

    executable = shutil.which("chromium")
    if executable is None:
        pytest.fail("Debian's chromium is needed for the browser tests (apt-get install chromium)")
    with playwright_sync.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=executable,
            headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking", *args],
        )
        try:
            yield browser
        finally:
            browser.close()
