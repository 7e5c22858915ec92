"""The survey server as a public one: each test is one defect of issue 16 ("Why"), found by trying it as an attacker.

Each of these failed on the app before the hardening (security.py, server.py,
export.py and the checks in validation.py) and passes after.
"""

from __future__ import annotations

import asyncio
import io
import logging
import os
import socket
import stat
import sys
import time
import warnings

import pandas as pd
import pytest
import yaml

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # Starlette would rather have httpx2
    from starlette.testclient import TestClient

from _survey_servers import survey_server

from study.commands import survey as commands
from study.commands.survey import build_app, export_responses
from study.errors import ProtocolError
from study.protocol import load_protocol
from study.survey import load_questionnaire
from study.survey.export import write_csv_atomically
from study.survey.storage import SurveyStore
from study.survey.validation import FormError, parse_demographics, parse_ratings

from _survey_data import QUESTIONNAIRE, played, write_protocol

ADMIN = "hardening-admin-token-0123456789"
ABOUT = {"age": "27", "gender": "male", "familiarity": "novice"}
SECURITY_HEADERS = ("content-security-policy", "x-content-type-options", "x-frame-options", "referrer-policy")


def with_text_question(tmp_path, anonymous=True, extra_ids=("occupation",)):
    """The paper's questionnaire with free-text demographics added (the paper's has none)."""
    data = yaml.safe_load(QUESTIONNAIRE.read_text())
    data["anonymous"] = anonymous
    for name in extra_ids:
        data["demographics"].append({"id": name, "label": f"Your {name}", "type": "text", "required": False})
    path = tmp_path / "questionnaire.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    return path


def text_protocol(tmp_path, videos_dir, survey=""):
    """A small protocol whose questionnaire has a free-text question ``occupation``."""
    path = write_protocol(tmp_path, survey=survey, robot_dir=videos_dir)
    custom = with_text_question(tmp_path)
    path.write_text(path.read_text().replace(f"questionnaire: {QUESTIONNAIRE}", f"questionnaire: {custom}"))
    return load_protocol(path)


@pytest.fixture
def client(protocol):
    with TestClient(build_app(protocol, ADMIN), follow_redirects=False) as c:
        yield c


def begin(client, **headers):
    response = client.post("/start", data={"consent": "yes"}, headers=headers)
    assert response.status_code == 303, response.text
    return response.headers["location"].split("/")[2]


def answer_all(client, token):
    client.post(f"/s/{token}/demographics", data=ABOUT)
    for position in (1, 2):
        html = client.get(f"/s/{token}/video/{position}").text
        names = sorted(set(__import__("re").findall(r'type="radio" name="([^"]+)"', html)))
        played(client, token, position)
        assert client.post(f"/s/{token}/video/{position}", data={n: "3" for n in names}).status_code == 303


# ---------------------------------------------------------------- amplification


def test_the_error_page_echoes_no_unknown_field_and_only_a_bounded_excerpt(client):
    token = begin(client)
    junk = {f"unknown_field_{i}_{'x' * 100}": "y" * 200 for i in range(150)}  # 50 kB, under the body limit
    reply = client.post(f"/s/{token}/demographics", data={**ABOUT, "age": "9" * 5000, **junk})
    assert reply.status_code == 400
    assert "unknown_field_" not in reply.text and "y" * 100 not in reply.text and "9" * 100 not in reply.text
    assert len(reply.content) < 20_000  # the page itself, not the request echoed


def test_a_huge_body_is_refused_before_it_is_read(client):
    token = begin(client)
    reply = client.post(f"/s/{token}/demographics", content=b"age=" + b"9" * 20_000_000)
    assert reply.status_code == 413 and len(reply.content) < 2_000


def test_pages_are_rendered_off_the_event_loop(client, monkeypatch):
    from study.survey import web

    loops = []

    def spy(template, **context):
        try:
            loops.append(asyncio.get_running_loop())
        except RuntimeError:
            loops.append(None)
        return original(template, **context)

    original = web.render
    monkeypatch.setattr(web, "render", spy)
    assert client.get("/").status_code == 200
    assert loops == [None]


# ---------------------------------------------------------------- CSV formula injection


FORMULAS = ['=HYPERLINK("http://x","y")', "+1+1", "-2+3", "@SUM(A1)", "\t=1"]


def test_write_csv_atomically_neutralises_formulas(tmp_path):
    frame = pd.DataFrame({"text": [*FORMULAS, "plain", "-"], "score": [1, -2, 3, 4, 5, 6, 7]})
    path = write_csv_atomically(frame, tmp_path / "out.csv")
    back = pd.read_csv(path, dtype=str, keep_default_na=False)
    assert back.text.tolist() == [f"'{v}" for v in FORMULAS] + ["plain", "'-"]
    assert back.score.tolist() == ["1", "-2", "3", "4", "5", "6", "7"]  # numbers stay numbers
    from study.survey.export import neutralise

    assert neutralise("\r=1") == "'\r=1"


def test_every_export_path_neutralises_formulas(tmp_path, videos_dir):
    protocol = text_protocol(tmp_path, videos_dir)
    with TestClient(build_app(protocol, ADMIN), follow_redirects=False) as client:
        token = begin(client)
        client.post(f"/s/{token}/demographics", data={**ABOUT, "occupation": "=cmd|' /C calc'!A0"})
        answer_all(client, token)
        web = client.get("/admin/responses.csv", headers={"Authorization": f"Bearer {ADMIN}"})
    assert web.status_code == 200
    assert pd.read_csv(io.StringIO(web.text), dtype=str).occupation.unique().tolist() == ["'=cmd|' /C calc'!A0"]
    path = export_responses(protocol)
    assert pd.read_csv(path, dtype=str).occupation.unique().tolist() == ["'=cmd|' /C calc'!A0"]


# ---------------------------------------------------------------- POST /start


def test_start_refuses_another_sites_origin(client):
    assert client.post("/start", data={"consent": "yes"}, headers={"Origin": "https://evil.example"}).status_code == 403
    assert client.post("/start", data={"consent": "yes"}, headers={"Sec-Fetch-Site": "cross-site"}).status_code == 403
    assert client.post("/start", data={"consent": "yes"}, headers={"Origin": "null"}).status_code == 403
    begin(client, Origin="http://testserver")  # the app's own pages post from its own origin
    # What a browser sends from the app's own page under Referrer-Policy: no-referrer.
    begin(client, Origin="null", **{"Sec-Fetch-Site": "same-origin"})


def test_start_is_throttled_per_client(client):
    codes = [client.post("/start", data={"consent": "yes"}).status_code for _ in range(40)]
    assert codes[:10] == [303] * 10
    assert codes.count(429) >= 15
    throttled = client.post("/start", data={"consent": "yes"})
    assert throttled.status_code == 429 and int(throttled.headers["retry-after"]) >= 1


# ---------------------------------------------------------------- the admin token


def test_the_admin_token_is_not_accepted_in_the_query_string(client):
    assert client.get("/admin", params={"token": ADMIN}).status_code == 401
    assert client.get("/admin/responses.csv", params={"token": ADMIN}).status_code == 401
    page = client.get("/admin", headers={"Authorization": f"Bearer {ADMIN}"})
    assert page.status_code == 200 and ADMIN not in page.text and "token=" not in page.text


def test_the_login_form_sets_a_strict_http_only_cookie(client):
    form = client.get("/admin")
    assert form.status_code == 401 and 'type="password"' in form.text
    wrong = client.post("/admin/login", data={"token": "wrong"})
    assert wrong.status_code == 403 and "set-cookie" not in wrong.headers
    login = client.post("/admin/login", data={"token": ADMIN})
    assert login.status_code == 303 and login.headers["location"] == "/admin"
    cookie = login.headers["set-cookie"]
    assert "httponly" in cookie.lower() and "samesite=strict" in cookie.lower() and "path=/admin" in cookie.lower()
    assert "secure" not in cookie.lower()  # plain HTTP here; behind TLS it is set (test below)
    assert client.get("/admin").status_code == 200  # the cookie does
    assert client.get("/admin/responses.csv").status_code == 200


def test_the_cookie_is_secure_behind_tls(protocol):
    with TestClient(build_app(protocol, ADMIN), base_url="https://survey.example", follow_redirects=False) as c:
        login = c.post("/admin/login", data={"token": ADMIN})
    assert "secure" in login.headers["set-cookie"].lower()
    assert login.headers["strict-transport-security"].startswith("max-age=")


def test_wrong_admin_tokens_are_throttled(client):
    codes = [client.get("/admin", headers={"Authorization": f"Bearer guess{i}"}).status_code for i in range(30)]
    assert codes[:5] == [403] * 5 and codes[-20:] == [429] * 20
    # Once throttled, even the right token waits: a guess cannot be told from a hit.
    assert client.get("/admin", headers={"Authorization": f"Bearer {ADMIN}"}).status_code == 429


def test_the_admin_token_is_long_and_never_printed_in_a_url(protocol, monkeypatch, capsys):
    import uvicorn

    token, configured = commands.admin_token(protocol)
    assert not configured and len(token) >= 20
    assert commands.admin_token(protocol)[0] != token
    monkeypatch.setenv(protocol.survey.web.admin_token_env, "short")
    with pytest.raises(ProtocolError, match="at least 20 characters"):
        commands.admin_token(protocol)
    monkeypatch.delenv(protocol.survey.web.admin_token_env)
    monkeypatch.setattr(uvicorn.Server, "run", lambda self, sockets=None: None)
    commands.serve(protocol, port=8123)
    printed = capsys.readouterr().out
    assert "token=" not in printed and "?" not in printed


def test_a_short_admin_token_in_the_protocol_is_refused(tmp_path):
    with pytest.raises(ProtocolError, match="admin_token"):
        load_protocol(write_protocol(tmp_path, survey="web: {admin_token: twelve-chars}\n"))


# ---------------------------------------------------------------- headers, timeouts, disconnects


def test_every_response_carries_the_security_headers(client):
    token = begin(client)
    client.post(f"/s/{token}/demographics", data=ABOUT)
    responses = {
        "page": client.get("/"),
        "404": client.get("/no/such/page"),
        "405": client.put("/"),
        "400": client.post("/start", content=b"--x\r\n", headers={"content-type": "multipart/form-data; boundary=x"}),
        "healthz": client.get("/healthz"),
        "media": client.get(f"/s/{token}/video/1/media"),
        "401": client.get("/admin"),
    }
    assert [r.status_code for r in responses.values()] == [200, 404, 405, 400, 200, 200, 401]
    for name, response in responses.items():
        missing = [h for h in SECURITY_HEADERS if h not in response.headers]
        assert not missing, f"{name}: {missing}"
        policy = response.headers["content-security-policy"]
        assert "default-src 'none'" in policy and "frame-ancestors 'none'" in policy, name
        assert "unsafe-inline" not in policy and "unsafe-eval" not in policy, name


def test_a_server_error_carries_the_security_headers_too(protocol, monkeypatch):
    from study.survey.storage import SurveyStore as Store

    def broken(self):
        raise RuntimeError("a bug")

    monkeypatch.setattr(Store, "summary", broken)
    with TestClient(build_app(protocol, ADMIN), raise_server_exceptions=False) as c:
        response = c.get("/admin", headers={"Authorization": f"Bearer {ADMIN}"})
    assert response.status_code == 500 and "a bug" not in response.text
    assert all(h in response.headers for h in SECURITY_HEADERS)


def test_the_inline_style_carries_the_policys_nonce(client):
    page = client.get("/")
    nonce = page.headers["content-security-policy"].split("'nonce-")[1].split("'")[0]
    assert f'<style nonce="{nonce}">' in page.text and len(nonce) >= 16
    assert client.get("/").headers["content-security-policy"] != page.headers["content-security-policy"]


@pytest.fixture
def live(tmp_path, videos_dir):
    """The app under uvicorn with :mod:`study.survey.server`'s settings (1 s timeouts), on a free port."""
    survey = "web: {limits: {body_timeout_s: 1, header_timeout_s: 1}}\n"
    protocol = load_protocol(write_protocol(tmp_path, survey=survey, robot_dir=videos_dir))
    limits = commands.server_limits(protocol)
    assert limits.body_timeout_s == 1 and limits.header_timeout_s == 1
    with survey_server(protocol, ADMIN) as (port, config):
        yield port, config


def raw(port, data, wait=5.0, close=False):
    """Send ``data``, then read what comes back within ``wait`` seconds (b"" if nothing)."""
    with socket.create_connection(("127.0.0.1", port), timeout=wait) as conn:
        conn.sendall(data)
        if close:
            return b""
        chunks = []
        try:
            while chunk := conn.recv(65536):
                chunks.append(chunk)
        except TimeoutError:
            pass
        return b"".join(chunks)


STALLED = (
    b"POST /start HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-www-form-urlencoded\r\n"
    b"Content-Length: 1000\r\n\r\nconsent=y"
)


def test_a_stalled_body_or_header_is_cut_off(live):
    port, config = live
    started = time.monotonic()
    reply = raw(port, STALLED, wait=6)
    assert reply.startswith(b"HTTP/1.1 408") and time.monotonic() - started < 4
    started = time.monotonic()
    assert raw(port, b"GET / HTTP/1.1\r\nHost: x\r\n", wait=6) in (b"", b"HTTP/1.1 408")  # headers never end
    assert time.monotonic() - started < 4
    assert config.limit_concurrency and config.h11_max_incomplete_event_size <= 16_384


def test_a_client_leaving_mid_body_is_one_log_line(live, caplog):
    port, _ = live
    caplog.set_level(logging.INFO)
    raw(port, STALLED, close=True)
    deadline = time.monotonic() + 5
    while not any("disconnected" in r.getMessage() for r in caplog.records) and time.monotonic() < deadline:
        time.sleep(0.05)
    lines = [r for r in caplog.records if r.levelno >= logging.WARNING or "disconnected" in r.getMessage()]
    assert len(lines) == 1 and "disconnected" in lines[0].getMessage()
    assert lines[0].exc_info is None and "\n" not in lines[0].getMessage()


# ---------------------------------------------------------------- digits and free text


@pytest.mark.parametrize("typed", ["２７", "𝟐𝟕", "2_7", "۲7", "۲٧", "+27", " 2 7 "])
def test_ages_are_ascii_digits_or_one_keyboards_digits(questionnaire, typed):
    with pytest.raises(FormError, match="whole number"):
        parse_demographics(questionnaire, {**ABOUT, "age": typed})
    assert parse_demographics(questionnaire, {**ABOUT, "age": " 27 "})["age"] == 27


@pytest.mark.parametrize("typed", ["۲۷", "٢٧"])
def test_an_age_typed_on_a_persian_or_arabic_keyboard_is_read(questionnaire, typed):
    # The Persian form's respondents type Persian digits; they are the same number, not an odd numeral.
    assert parse_demographics(questionnaire, {**ABOUT, "age": typed})["age"] == 27


@pytest.mark.parametrize("typed", ["٣", "３", "𝟑", "۳", "+3", "3_0"])
def test_only_ascii_digits_are_scores(questionnaire, typed):
    with pytest.raises(FormError, match="score from 1 to 5"):
        parse_ratings(questionnaire, ["s1"], {"s1": typed})
    assert parse_ratings(questionnaire, ["s1"], {"s1": "3"}) == {"s1": 3}


@pytest.mark.parametrize("text", ["nurse\x00", "a\u202eb", "line\nbreak", "bell\x07", "\u2066x\u2069"])
def test_free_text_refuses_control_characters(tmp_path, text):
    questionnaire = load_questionnaire(with_text_question(tmp_path))
    with pytest.raises(FormError, match="control character"):
        parse_demographics(questionnaire, {**ABOUT, "occupation": text})
    # Persian text with its zero-width non-joiner is ordinary text.
    assert parse_demographics(questionnaire, {**ABOUT, "occupation": "می\u200cخواهم"})["occupation"] == "می\u200cخواهم"


# ---------------------------------------------------------------- anonymity


@pytest.mark.parametrize(
    "field",
    [
        "full_name",
        "student_id",
        "phone_number",
        "email_address",
        "home_address",
        "matriculation_number",
        # Accepted before issue 30:
        "contact",
        "postal_code",
        "birthday",
        "initials",
        "dob",
        "code_melli",
        "shomare_tamas",
    ],
)
def test_identifying_field_names_are_caught_by_pattern(tmp_path, field):
    with pytest.raises(ProtocolError, match="identifies a respondent"):
        load_questionnaire(with_text_question(tmp_path, extra_ids=(field,)))
    assert load_questionnaire(with_text_question(tmp_path, anonymous=False, extra_ids=(field,)))


@pytest.mark.parametrize(
    "label",
    [
        "Your e-mail address",
        "Date of birth",
        "Your initials",
        "نام و نام خانوادگی",
        "شماره تماس",
        "کد پستی",
        "تاریخ تولد",
    ],
)
def test_a_question_that_asks_for_an_identifier_is_caught_by_its_text(tmp_path, label):
    path = with_text_question(tmp_path, extra_ids=("q7",))
    path.write_text(path.read_text().replace("label: Your q7", f"label: {label}"))
    with pytest.raises(ProtocolError, match=r"q7: its text .* identifies a respondent"):
        load_questionnaire(path)


def test_a_translation_that_asks_for_an_identifier_is_refused(tmp_path):
    # The Persian translation of an innocuous question (occupation) asking for a contact number instead.
    from study.survey.i18n import load_translations

    english = with_text_question(tmp_path)
    data = yaml.safe_load((QUESTIONNAIRE.parent / "nao_gaze_evaluation.fa.yaml").read_text())
    data["demographics"]["occupation"] = {"label": "شغل شما"}
    (tmp_path / "questionnaire.fa.yaml").write_text(yaml.safe_dump(data, allow_unicode=True))
    assert "fa" in load_translations(english, load_questionnaire(english))  # the shipped texts pass
    data["demographics"]["occupation"] = {"label": "شماره تماس شما"}
    (tmp_path / "questionnaire.fa.yaml").write_text(yaml.safe_dump(data, allow_unicode=True))
    with pytest.raises(ProtocolError, match=r"questionnaire.fa.yaml: demographics.occupation.label: 'تماس' asks for"):
        load_translations(english, load_questionnaire(english))


def test_exports_band_ages_and_round_timestamps(protocol, client):
    token = begin(client)
    answer_all(client, token)
    export = client.get("/admin/responses.csv", headers={"Authorization": f"Bearer {ADMIN}"})
    table = pd.read_csv(io.StringIO(export.text), dtype=str)
    assert table.age.unique().tolist() == ["25-29"]
    for column in ("started_at", "answered_at", "submitted_at"):
        assert table[column].str.fullmatch(r"\d{4}-\d\d-\d\d").all(), column  # the day only
    written = pd.read_csv(export_responses(protocol), dtype=str)
    assert written.age.unique().tolist() == ["25-29"]


def test_exact_ages_and_times_when_the_protocol_asks(tmp_path, videos_dir):
    survey = "export: {exact_age: true, timestamp_resolution: second}\n"
    protocol = load_protocol(write_protocol(tmp_path, survey=survey, robot_dir=videos_dir))
    with TestClient(build_app(protocol, ADMIN), follow_redirects=False) as client:
        token = begin(client)
        answer_all(client, token)
    table = pd.read_csv(export_responses(protocol), dtype=str)
    assert table.age.unique().tolist() == ["27"]
    assert not table.started_at.str.endswith(":00:00+00:00").all() or time.gmtime().tm_min == 0


def test_respondent_codes_are_random(client, protocol):
    tokens = [begin(client) for _ in range(3)]
    for token in tokens:
        client.post(f"/s/{token}/demographics", data=ABOUT)
    with commands.open_web_store(protocol) as store:
        codes = [r.code for r in store.respondents()]
    assert len(set(codes)) == 3
    assert not any(code in {"W0001", "W0002", "W0003"} for code in codes)
    assert all(len(code) >= 9 and code.startswith("W") for code in codes)


def test_the_database_is_readable_by_its_owner_only(tmp_path, questionnaire):
    old = os.umask(0o022)
    try:
        path = tmp_path / "db" / "survey.sqlite"
        with SurveyStore(f"sqlite:///{path}", questionnaire, ["screen", "vr"], 1) as store:
            store.start("web")
        for file in path.parent.iterdir():
            assert stat.S_IMODE(file.stat().st_mode) & 0o077 == 0, file.name
    finally:
        os.umask(old)


# ---------------------------------------------------------------- the database driver


def test_a_missing_database_driver_is_one_clear_line(questionnaire, monkeypatch):
    monkeypatch.setitem(sys.modules, "psycopg", None)
    monkeypatch.setitem(sys.modules, "psycopg2", None)
    with pytest.raises(ProtocolError) as caught:
        SurveyStore("postgresql://survey@127.0.0.1:1/answers", questionnaire, ["screen", "vr"], 1)
    message = str(caught.value)
    assert "\n" not in message and "psycopg" in message and "study[postgres]" in message


def test_a_plain_postgresql_url_uses_psycopg(questionnaire):
    # psycopg 3 is the driver the postgres extra installs; the URL need not name it.
    with pytest.raises(ProtocolError, match="cannot open the response database"):
        SurveyStore("postgresql://survey@127.0.0.1:1/answers", questionnaire, ["screen", "vr"], 1)


def test_logging_out_ends_the_session_on_the_server(client):
    login = client.post("/admin/login", data={"token": ADMIN})
    session = login.cookies["study_admin"]
    assert ADMIN not in login.headers["set-cookie"] and len(session) >= 40
    assert client.get("/admin").status_code == 200 and 'action="/admin/logout"' in client.get("/admin").text
    out = client.post("/admin/logout")
    assert out.status_code == 303 and out.headers["location"] == "/admin/login"
    assert 'study_admin=""' in out.headers["set-cookie"] and "max-age=0" in out.headers["set-cookie"].lower()

    # The old cookie, kept and sent again (a copied cookie jar): the server has ended it.
    def holding(value):
        client.cookies.clear()
        client.cookies.set("study_admin", value)
        return client

    assert holding(session).get("/admin").status_code == 401
    # Two logins are two sessions: ending one leaves the other.
    first = client.post("/admin/login", data={"token": ADMIN}).cookies["study_admin"]
    second = client.post("/admin/login", data={"token": ADMIN}).cookies["study_admin"]
    holding(first).post("/admin/logout")
    assert holding(first).get("/admin").status_code == 401
    assert holding(second).get("/admin").status_code == 200


def test_an_admin_session_ends_on_the_servers_clock():
    from starlette.requests import Request
    from starlette.responses import Response

    from study.survey.security import ADMIN_SESSION_S, AdminGate

    now = [1000.0]
    gate = AdminGate(ADMIN, clock=lambda: now[0])

    def request(cookie=None):
        headers = [(b"cookie", f"study_admin={cookie}".encode())] if cookie else []
        return Request(
            {
                "type": "http",
                "headers": headers,
                "client": ("127.0.0.1", 1),
                "scheme": "http",
                "server": ("x", 80),
                "path": "/admin",
                "query_string": b"",
                "method": "GET",
            }
        )

    response = gate.log_in(Response(), request())
    session = response.headers["set-cookie"].split(";")[0].split("=", 1)[1]
    assert f"Max-Age={ADMIN_SESSION_S}" in response.headers["set-cookie"]
    now[0] += ADMIN_SESSION_S - 1
    assert gate.check(request(session)) == (200, 0.0)
    now[0] += 2  # eight hours after the login, whatever the browser still holds
    assert gate.check(request(session)) == (401, 0.0)
    # A cookie the server never made (or one from before a restart) is no session either.
    assert AdminGate(ADMIN).check(request(session)) == (401, 0.0)
