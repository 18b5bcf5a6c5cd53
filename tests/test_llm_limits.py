"""LLM client under hostile servers and bad configuration (issue 12, classes 2, 4 and 8)."""

from __future__ import annotations

import json
import re
import time
from http.server import BaseHTTPRequestHandler

import pytest
from conftest import local_http_server
from hypothesis import given, settings
from hypothesis import strategies as st

from dualgraph.app.cli import main
from dualgraph.language import LLMClient, LLMError, TaskGraph
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.jsonio import MAX_JSON_DEPTH, nesting_depth, parse_json

VALID = {
    "tasks": [{"name": "A", "center": [10, 20]}, {"name": "B", "center": [30, 40]}],
    "deps": [["A", "B"]],
}
HUGE_REPLIES = {
    "401-digit integer": '{"tasks": [{"name": "A", "center": [' + "9" * 401 + ", 1]}]}",
    "5000-digit integer": '{"tasks": [{"name": "A", "center": [1, 1], "data": ' + "1" * 5000 + "}]}",
    "100000 nested brackets": "[" * 100_000 + "]" * 100_000,
    "100000 nested objects": '{"a": ' * 100_000 + "1" + "}" * 100_000,
}


def _envelope(content: str) -> bytes:
    return json.dumps({"choices": [{"message": {"role": "assistant", "content": content}}]}).encode()


class _Handler(BaseHTTPRequestHandler):
    """Answers from ``server.script``: a list of ``(kind, payload)``; records every request."""

    def log_message(self, *args):
        pass

    def do_POST(self):
        srv = self.server
        self.rfile.read(int(self.headers["Content-Length"]))
        srv.requests.append(self.path)
        kind, payload = srv.script.pop(0) if srv.script else ("status", 503)
        try:
            if kind == "content":
                self._send(200, _envelope(payload))
            elif kind == "status":
                self._send(payload, b"no more answers")
            elif kind == "redirect":
                self.send_response(302)
                self.send_header("Location", payload)
                self.send_header("Content-Length", "0")
                self.end_headers()
            elif kind == "dribble_body":  # headers at once, then 1 byte every `payload` s
                body = _envelope(json.dumps(VALID))
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.flush()
                self._dribble(body, payload)
            elif kind == "dribble_headers":  # the status line and headers themselves, byte by byte
                self._dribble(b"HTTP/1.0 200 OK\r\nContent-Type: application/json\r\n" * 20, payload)
        except OSError:  # the client gave up
            pass

    def _dribble(self, data: bytes, pause: float):
        for k in range(min(len(data), 60)):  # at most 60 pauses: the thread ends even if nobody reads
            self.wfile.write(data[k : k + 1])
            self.wfile.flush()
            time.sleep(pause)

    def _send(self, code: int, data: bytes):
        self.send_response(code)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)


@pytest.fixture
def server():
    with local_http_server(_Handler, requests=[], script=[]) as srv:
        yield srv


# ---------------------------------------------------------------------------------------------- class 2
@pytest.mark.parametrize("reply", list(HUGE_REPLIES.values()), ids=list(HUGE_REPLIES))
def test_huge_or_deep_reply_is_an_invalid_reply_and_retried(server, reply):
    server.script = [("content", reply), ("content", json.dumps(VALID))]
    graph = LLMClient(base_url=server.base_url, timeout=5, max_retries=1).text_to_graph("x")
    assert graph == TaskGraph.from_dict(VALID) and len(server.requests) == 2


@pytest.mark.parametrize("reply", list(HUGE_REPLIES.values()), ids=list(HUGE_REPLIES))
def test_huge_or_deep_replies_end_in_a_clear_error(server, reply):
    server.script = [("content", reply)] * 3
    client = LLMClient(base_url=server.base_url, timeout=5, max_retries=2)
    with pytest.raises(
        LLMError,
        match=r"no valid task graph after 3 attempts; last reply was not valid JSON \(",
    ):
        client.text_to_graph("x")
    assert len(server.requests) == 3


def test_replies_are_read_by_the_bounded_json_reader():
    assert parse_json('{"a": [1, -2, 3.5, "[[{"]}', "reply") == {"a": [1, -2, 3.5, "[[{"]}
    assert nesting_depth('["\\"[", [[]]]') == 3
    assert parse_json("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH, "reply") is not None
    for bad, msg in [
        ("[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1), "nested deeper than"),
        ("1" * 4301, "4301 digits"),
        ("-" + "9" * 401, "401 digits"),
        ("[1e999]", "overflows a float"),
    ]:
        with pytest.raises(ValidationError, match=msg):
            parse_json(bad, "reply")
    with pytest.raises(ValidationError, match="invalid JSON at line"):
        parse_json(
            "[" * 10 + '"' + '\\"' * 100_000, "reply"
        )  # unterminated: one linear scan, then json's error


@settings(max_examples=60, deadline=None)
@given(st.recursive(st.none() | st.integers() | st.text(max_size=5), lambda c: st.lists(c, max_size=3)))
def test_bounded_reader_agrees_with_json_within_the_limits(value):
    text = json.dumps(value)
    if nesting_depth(text) <= MAX_JSON_DEPTH:
        assert parse_json(text, "reply") == json.loads(text)


def test_schema_rejects_integers_beyond_the_float_range():
    from dualgraph.physics.errors import ValidationError

    for task, field in [
        ({"name": "A", "center": [10**400, 1]}, "tasks[0].center[0]"),
        ({"name": "A", "center": [1, 1], "data": 2**1024 - 1}, "tasks[0].data"),
    ]:
        with pytest.raises(ValidationError, match="must be finite, got an integer of about") as e:
            TaskGraph.from_dict({"tasks": [task]})
        assert e.value.field == field


# ---------------------------------------------------------------------------------------------- class 4
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"base_url": "http://[::1"}, "base_url"),
        ({"base_url": "http://host:99999/v1"}, "base_url"),
        ({"base_url": "http:///v1"}, "base_url"),
        ({"base_url": "ftp://host/v1"}, "base_url"),
        ({"base_url": 3}, "base_url"),
        ({"timeout": float("inf")}, "timeout"),
        ({"timeout": float("nan")}, "timeout"),
        ({"timeout": 0}, "timeout"),
        ({"timeout": "2"}, "timeout"),
        ({"timeout": True}, "timeout"),
        ({"max_retries": 1.5}, "max_retries"),
    ],
)
def test_client_configuration_errors_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}: "):
        LLMClient(**kwargs)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--base-url", "http://[::1"], "base_url"),
        (["--base-url", "http://h/v1", "--timeout", "inf"], "timeout"),
    ],
)
def test_cli_configuration_errors_exit_2_with_one_line(capsys, args, field):
    assert main(["nl2graph", "A at (1, 2)", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(rf"error: (--)?{field}: ", err) and "Traceback" not in err


# ---------------------------------------------------------------------------------------------- class 8
@pytest.mark.parametrize("kind", ["dribble_body", "dribble_headers"])
def test_timeout_is_a_total_deadline(server, kind):
    server.script = [(kind, 0.5)]  # 1 byte per 0.5 s: a per-read timeout of 2 s never fires
    client = LLMClient(base_url=server.base_url, timeout=2, max_retries=3)
    t0 = time.monotonic()
    with pytest.raises(LLMError, match="timed out after 2 s"):
        client.text_to_graph("x")
    assert time.monotonic() - t0 < 3.5 and len(server.requests) == 1


def test_redirect_to_a_non_http_scheme_is_refused(server):
    server.script = [("redirect", "ftp://127.0.0.1/reply.json")]
    with pytest.raises(LLMError, match=r"redirected \(HTTP 302\) to a non-http\(s\) URL, refused: 'ftp://"):
        LLMClient(base_url=server.base_url, timeout=5).text_to_graph("x")
    assert len(server.requests) == 1


@pytest.mark.parametrize(("key", "what"), [("sk-abc\ndef", "control character"), ("sk-€", "non-Latin-1")])
def test_unsendable_api_key_is_a_clear_error_naming_api_key(server, monkeypatch, key, what):
    monkeypatch.setenv("MY_KEY", key)
    client = LLMClient(base_url=server.base_url, api_key_env="MY_KEY", timeout=5)
    with pytest.raises(LLMError, match=f"^api_key: the value of \\$MY_KEY holds .*{what}") as e:
        client.text_to_graph("x")
    assert key not in str(e.value) and server.requests == []  # never sent, never echoed
