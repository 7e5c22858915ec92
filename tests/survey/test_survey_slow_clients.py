"""Slow clients: a request answered before its body is read closes its connection; the deployment doc's
limits hold as written; 200 clients trickling bytes do not keep ``/healthz`` waiting (all on 127.0.0.1)."""

from __future__ import annotations

import os
import signal
import socket
import threading
import time

import pytest
from _slow_clients import SlowLoad, p95, probe_health
from _survey_servers import free_port, start_serve, survey_server, wait_until_healthy

from study.protocol import load_protocol
from study.survey.security import LINGER_S

from _survey_data import write_protocol

ADMIN = "admin-token-for-slow-client-tests-0123"


@pytest.fixture
def threaded(tmp_path, videos_dir):
    """The app under uvicorn with :mod:`study.survey.server`'s settings, in a thread (1 s timeouts)."""
    survey = "web: {limits: {body_timeout_s: 1, header_timeout_s: 1}}\n"
    protocol = load_protocol(write_protocol(tmp_path, survey=survey, robot_dir=videos_dir))
    with survey_server(protocol, ADMIN) as (port, _):
        yield port


@pytest.fixture
def served(tmp_path, videos_dir):
    """``study serve`` in its own process with the default limits (as docs/deployment.md gives them)."""
    protocol = write_protocol(tmp_path, robot_dir=videos_dir)
    port = free_port()
    process = start_serve(protocol, port, {**os.environ, "STUDY_SURVEY_ADMIN_TOKEN": ADMIN})
    try:
        wait_until_healthy(f"http://127.0.0.1:{port}", process, 60)
        yield port
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(20)


def exchange(port: int, data: bytes, wait_s: float) -> tuple[bytes, float]:
    """Send ``data`` (and nothing more); what comes back until the server closes, and when it closed (s)."""
    started = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=wait_s) as conn:
        conn.sendall(data)
        chunks = []
        try:
            while chunk := conn.recv(65536):
                chunks.append(chunk)
        except TimeoutError:
            return b"".join(chunks), float("inf")  # still open
    return b"".join(chunks), time.monotonic() - started


def partial_post(path: str, extra: bytes = b"") -> bytes:
    return (
        f"POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-www-form-urlencoded\r\n".encode()
        + extra
        + b"Content-Length: 4000\r\n\r\nage=3"
    )


@pytest.mark.parametrize(
    ("request_bytes", "status"),
    [
        (partial_post("/s/no-such-token/demographics"), b"404"),  # unknown respondent: the body is never read
        (partial_post("/start", b"Origin: https://elsewhere.example\r\n"), b"403"),  # refused before the app
        (partial_post("/admin/login", b""), None),  # read by the app: the body deadline (1 s here) answers
    ],
)
def test_a_request_answered_before_its_body_is_read_closes_its_connection(threaded, request_bytes, status):
    reply, closed_after = exchange(threaded, request_bytes, wait_s=5)
    if status is None:
        assert reply.startswith(b"HTTP/1.1 408") and 0.8 < closed_after < 3
    else:
        # Before: the answer came, and the connection stayed open for as long as the client trickled.
        # Now the rest of the body is waited for LINGER_S at most (so that a client sending it at once
        # gets the answer, not a reset), then the answer comes and the connection closes.
        assert reply.startswith(b"HTTP/1.1 " + status) and 1.5 < closed_after < LINGER_S + 1
    assert b"connection: close" in reply.lower()


def test_an_early_answer_to_a_whole_body_is_read_intact(threaded):
    # A form posted at once to an unknown link: its body is read before the connection closes, so the
    # client gets the 404 page, never a reset (closing on unread bytes resets the connection).
    body = b"age=30&" + b"x" * 30_000
    head = b"POST /s/no-such-token/demographics HTTP/1.1\r\nHost: x\r\n"
    head += b"Content-Type: application/x-www-form-urlencoded\r\nContent-Length: %d\r\n\r\n" % len(body)
    for _ in range(20):
        reply, closed_after = exchange(threaded, head + body, wait_s=5)
        assert reply.startswith(b"HTTP/1.1 404") and b"Survey link not found" in reply and closed_after < 1


def test_a_complete_request_keeps_its_connection(threaded):
    reply, closed_after = exchange(threaded, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n", wait_s=0.5)
    assert reply.startswith(b"HTTP/1.1 200") and b"connection: close" not in reply.lower()
    assert closed_after == float("inf")  # kept alive (uvicorn's 5 s keep-alive closes it later)


def test_a_full_server_closes_its_slowest_connection_for_a_new_request(tmp_path, videos_dir):
    # max_connections 20, all held by clients that never finish their headers: before, /healthz got
    # uvicorn's 503 until they left; now the newcomer's arrival closes the oldest of them.
    survey = "web: {limits: {max_connections: 20}}\n"
    protocol = load_protocol(write_protocol(tmp_path, survey=survey, robot_dir=videos_dir))
    slow = []
    with survey_server(protocol, ADMIN) as (port, _):
        try:
            for _ in range(20):
                conn = socket.create_connection(("127.0.0.1", port), timeout=5)
                conn.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nX-Slow: ")
                slow.append(conn)
            time.sleep(0.3)
            for _ in range(3):
                reply, _ = exchange(port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n", 5)
                assert reply.startswith(b"HTTP/1.1 200"), reply[:40]
            # The oldest slow connection was closed to make room (its unread bytes make the close a reset).
            slow[0].settimeout(2)
            try:
                assert slow[0].recv(10) == b""
            except ConnectionResetError:
                pass
        finally:
            for conn in slow:
                conn.close()


@pytest.mark.slow
def test_the_deployment_docs_limits_hold_as_written(served):
    # docs/deployment.md: larger bodies get 413 before they are read; a body that has not arrived after
    # 10 s gets 408 and the connection is closed; a connection without its headers after 10 s is closed.
    big = b"POST /start HTTP/1.1\r\nHost: x\r\nContent-Length: 70000\r\n\r\n"
    reply, closed_after = exchange(served, big, wait_s=5)
    assert reply.startswith(b"HTTP/1.1 413") and closed_after < 1
    results = {}

    def run(name, data):
        results[name] = exchange(served, data, wait_s=20)

    threads = [
        threading.Thread(target=run, args=("body", partial_post("/start"))),
        threading.Thread(target=run, args=("headers", b"GET / HTTP/1.1\r\nHost: x\r\n")),
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(30)
    reply, closed_after = results["body"]
    assert reply.startswith(b"HTTP/1.1 408") and 9.5 < closed_after < 11.5
    reply, closed_after = results["headers"]
    assert reply == b"" and 9.5 < closed_after < 11.5


@pytest.mark.slow
def test_200_slow_clients_do_not_hold_healthz(served):
    # 200 connections (the default max_connections) trickling a byte every 0.5 s: headers that never end,
    # bodies to a page that answers 404 unread, bodies to the login form. Before: /healthz got 503 until they left.
    load = SlowLoad(served, clients=200)
    load.start()
    try:
        # Those answered at once (a third) spend most of each second reconnecting: about 140 open at a time.
        deadline = time.monotonic() + 10
        while load.open_now() < 130 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert load.open_now() >= 130
        times, statuses = probe_health(served, probes=60, pause_s=0.05)
        still_open = load.open_now()
    finally:
        load.stop()
    print(f"/healthz under 200 slow clients: p95 {p95(times):.1f} ms, max {max(times):.1f} ms, {dict(statuses)}")
    assert statuses == {"200": 60}
    assert p95(times) < 100
    assert still_open >= 120  # the pressure lasted while /healthz was timed
    assert load.closed_by_server[1] > 0  # the early 404s closed their connections
