from __future__ import annotations

import argparse
import json
import socket
import time
from http.server import BaseHTTPRequestHandler

import numpy as np
import pytest
from conftest import local_http_server

from dualgraph.app.nl2graph import add_nl2graph_parser
from dualgraph.language import (
    DEFAULTS,
    TASK_GRAPH_JSON_SCHEMA,
    LLMClient,
    LLMError,
    NamedTask,
    TaskGraph,
    build_scenario,
    parse_text,
    text_to_graph,
    to_scenario_tasks,
)
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.scenario import UAV, Scenario

VALID = {
    "tasks": [{"name": "A", "center": [10, 20]}, {"name": "B", "center": [30, 40]}],
    "deps": [["A", "B"]],
}
CYCLE = {
    "tasks": [{"name": "A", "center": [10, 20]}, {"name": "B", "center": [30, 40]}],
    "deps": [["A", "B"], ["B", "A"]],
}
MAX_REQUESTS = 8


# ---------------------------------------------------------------------------------------------- local server
class _Handler(BaseHTTPRequestHandler):
    def log_message(self, *args):  # keep pytest output clean
        pass

    def do_POST(self):
        srv = self.server
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        srv.requests.append({"path": self.path, "body": body, "auth": self.headers.get("Authorization")})
        if len(srv.requests) > MAX_REQUESTS or not srv.answers:
            self._send(503, b"no more canned answers")
            return
        kind, payload = srv.answers.pop(0)
        if kind == "sleep":
            time.sleep(payload)
            kind, payload = "content", json.dumps(VALID)
        if kind == "status":
            self._send(payload, b"internal error")
        elif kind == "raw":
            self._send(200, payload.encode())
        else:
            reply = {"choices": [{"index": 0, "message": {"role": "assistant", "content": payload}}]}
            self._send(200, json.dumps(reply).encode())

    def _send(self, code: int, data: bytes):
        try:
            self.send_response(code)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
        except OSError:  # the client gave up (timeout test)
            pass


@pytest.fixture
def server():
    with local_http_server(_Handler, requests=[], answers=[]) as srv:
        yield srv


def test_llm_retry_feeds_errors_back_and_succeeds(server, monkeypatch):
    monkeypatch.delenv("DUALGRAPH_LLM_API_KEY", raising=False)
    server.answers = [
        ("content", "this is not {json"),
        ("content", json.dumps(CYCLE)),
        ("content", json.dumps(VALID)),
    ]
    client = LLMClient(base_url=server.base_url, model="m1", timeout=5, max_retries=2)
    graph = client.text_to_graph("survey A then B")
    assert graph == TaskGraph.from_dict(VALID)
    assert len(server.requests) == 3
    first = server.requests[0]
    assert first["path"] == "/v1/chat/completions" and first["auth"] is None
    assert first["body"]["model"] == "m1"
    assert first["body"]["response_format"] == {"type": "json_object"}
    system, user = first["body"]["messages"]
    assert system["role"] == "system" and '"additionalProperties"' in system["content"]
    assert user == {"role": "user", "content": "survey A then B"}
    last = server.requests[2]["body"]["messages"]
    assert [m["role"] for m in last] == ["system", "user", "assistant", "user", "assistant", "user"]
    assert last[2]["content"] == "this is not {json"
    assert "not valid JSON" in last[3]["content"]
    assert "deps: cycle A -> B -> A" in last[5]["content"]


def test_llm_api_key_from_environment(server, monkeypatch):
    monkeypatch.setenv("MY_KEY_VAR", "sk-test")
    server.answers = [("content", json.dumps(VALID))]
    LLMClient(base_url=server.base_url, api_key_env="MY_KEY_VAR", timeout=5).text_to_graph("x")
    assert server.requests[0]["auth"] == "Bearer sk-test"


def test_llm_gives_up_after_max_retries(server):
    server.answers = [("content", "[1, 2]"), ("content", '{"tasks": []}'), ("content", "unused")]
    client = LLMClient(base_url=server.base_url, timeout=5, max_retries=1)
    with pytest.raises(LLMError, match=r"after 2 attempts.*tasks: must hold at least one task"):
        client.text_to_graph("x")
    assert len(server.requests) == 2


def test_llm_accepts_code_fence(server):
    server.answers = [("content", "```json\n" + json.dumps(VALID) + "\n```")]
    assert LLMClient(base_url=server.base_url, timeout=5).text_to_graph("x").names == ("A", "B")


def test_llm_timeout_is_a_clear_error(server):
    server.answers = [("sleep", 1.0)]
    client = LLMClient(base_url=server.base_url, timeout=0.2, max_retries=3)
    t0 = time.perf_counter()
    with pytest.raises(LLMError, match="timed out after 0.2 s"):
        client.text_to_graph("x")
    assert time.perf_counter() - t0 < 1.0 and len(server.requests) == 1  # no retry on transport errors


def test_llm_http_500_is_a_clear_error(server):
    server.answers = [("status", 500)]
    with pytest.raises(LLMError, match="HTTP 500.*internal error"):
        LLMClient(base_url=server.base_url, timeout=5).text_to_graph("x")


def test_llm_malformed_envelope_and_bad_urls(server):
    server.answers = [("raw", '{"no": "choices"}')]
    with pytest.raises(LLMError, match="malformed chat-completions response"):
        LLMClient(base_url=server.base_url, timeout=5).text_to_graph("x")
    with pytest.raises(ValueError, match="base_url"):
        LLMClient(base_url="file:///etc/passwd")
    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    closed = LLMClient(base_url=f"http://127.0.0.1:{port}/v1", timeout=2)
    with pytest.raises(LLMError, match="cannot reach"):
        closed.chat([{"role": "user", "content": "x"}])


def test_text_to_graph_dispatch_and_cli(server):
    assert text_to_graph("A at (1, 2)").names == ("A",)
    server.answers = [("content", json.dumps(VALID)), ("status", 500)]
    assert text_to_graph("anything", LLMClient(base_url=server.base_url, timeout=5)).names == ("A", "B")
    parser = argparse.ArgumentParser()
    add_nl2graph_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["nl2graph", "A at (1, 2); then B at (3, 4)"])
    assert args.func(args)["deps"] == [["A", "B"]]
    args = parser.parse_args(
        ["nl2graph", "x", "--base-url", server.base_url, "--timeout", "5", "--retries", "0"]
    )
    from dualgraph.app.cli import CLIError

    with pytest.raises(CLIError, match="HTTP 500"):
        args.func(args)


# ---------------------------------------------------------------------------------------------- parser
EXAMPLE = (
    "survey A at (20, 30) radius 5; then analyse B at (50, 60); C at (10, 80) after A and B; "
    "D at (70, 20) data 12 deadline 40"
)


def test_parser_example():
    g = parse_text(EXAMPLE)
    assert g.names == ("A", "B", "C", "D")
    assert g.deps == (("A", "B"), ("A", "C"), ("B", "C"))
    a, b, c, d = g.tasks
    assert a == NamedTask("A", (20.0, 30.0), "survey", radius=5.0)
    assert b.description == "analyse" and b.radius == DEFAULTS["radius"]
    assert c.description == "" and c.center == (10.0, 80.0)
    assert (d.data, d.deadline) == (12.0, 40.0)


@pytest.mark.parametrize(
    ("text", "names", "deps"),
    [
        ("A at (1, 2)", ("A",), ()),
        ("  take photos of bridge at (1.5,-2) ;; ", ("bridge",), ()),
        ("A at (0, 0)\nThen B at (1, 1)\nthen, C at (2, 2)", ("A", "B", "C"), (("A", "B"), ("B", "C"))),
        ("X at (0, 0); Y at (1, 1); Z at (2, 2) after X, Y", ("X", "Y", "Z"), (("X", "Z"), ("Y", "Z"))),
        (
            "Z at (2, 2) after X, Y and W; X at (0, 0); Y at (1, 1); W at (3, 3)",
            ("Z", "X", "Y", "W"),
            (("X", "Z"), ("Y", "Z"), ("W", "Z")),
        ),
        ("A at (0, 0); then B at (1, 1) after A", ("A", "B"), (("A", "B"),)),
        ("A AT (0, 0) RADIUS 2 m, DATA 8 Mbit, CYCLES 3 Gcycles/Mbit, WEIGHT 2, DEADLINE 30 s", ("A",), ()),
        (
            "scan site-1 at (5, 5) after site_0; scan site_0 at (1, 1)",
            ("site-1", "site_0"),
            (("site_0", "site-1"),),
        ),
    ],
)
def test_parser_phrasings(text, names, deps):
    g = parse_text(text)
    assert g.names == names and g.deps == deps


def test_parser_fields_and_units():
    (t,) = parse_text(
        "A at (0, 0) radius 2 m, data 8 Mbit, cycles 3 Gcycles/Mbit, weight 2, deadline 30 s"
    ).tasks
    assert (t.radius, t.data, t.cycles_per_bit, t.weight, t.deadline) == (2, 8, 3, 2, 30)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "no task clause found"),
        ("fly to A (1, 2)", "clause 1 ('fly to A (1, 2)'): expected '[verb] NAME at (x, y) ...'"),
        ("at (1, 2)", "expected a task name before 'at'"),
        ("A at (1, 2) speed 3", "unexpected 'speed'"),
        ("A at (1, 2) radius", "'radius' needs a number"),
        ("A at (1, 2) radius 2 radius 3", "'radius' given twice"),
        ("A at (1, 2) after", "'after' needs at least one task name"),
        ("A at (1, 2) after (B)", "expected a task name after 'after'"),
        ("then A at (1, 2)", "'then' needs a previous clause"),
        ("A at (1, 2); A at (3, 4)", "clause 2 ('A at (3, 4)'): task 'A' is already defined in clause 1"),
        ("A at (1, 2) after A", "cannot come after itself"),
        ("A at (1, 2); B at (3, 4) after Z", "clause 2 ('B at (3, 4) after Z'): unknown task 'Z'"),
        ("A at (1, 2) after B; B at (3, 4) after A", "cycle A -> B -> A"),
        ("A at (1, 2) radius -2", "clause 1 ('A at (1, 2) radius -2'): radius must be >= 0, got -2"),
        ("A at (1, 2) deadline 0", "deadline must be > 0, got 0"),
    ],
)
def test_parser_errors(text, message):
    with pytest.raises(ValidationError) as e:
        parse_text(text)
    assert e.value.field == "text" and message in str(e.value)


def test_parser_rejects_non_string():
    with pytest.raises(ValidationError, match="text: must be a string"):
        parse_text(None)


# ---------------------------------------------------------------------------------------------- schema
def test_schema_defaults_and_round_trip():
    g = TaskGraph.from_dict(VALID)
    d = g.to_dict()
    assert d["tasks"][0] == {"name": "A", "center": [10.0, 20.0], **DEFAULTS}
    assert TaskGraph.from_dict(d) == g and TaskGraph.from_dict(json.loads(json.dumps(d))) == g
    assert TaskGraph.from_dict({"tasks": [{"name": "A", "center": [0, 0]}]}).deps == ()
    assert g.index("B") == 1 and g.index_deps() == ((0, 1),)


def test_json_schema_matches_the_dataclass():
    props = TASK_GRAPH_JSON_SCHEMA["properties"]["tasks"]["items"]["properties"]
    assert set(props) == set(NamedTask.__dataclass_fields__)
    for k, v in DEFAULTS.items():
        assert props[k]["default"] == v
    assert TASK_GRAPH_JSON_SCHEMA["properties"]["tasks"]["items"]["required"] == ["name", "center"]
    json.dumps(TASK_GRAPH_JSON_SCHEMA)


def _task(**kw):
    return {"name": "A", "center": [0, 0], **kw}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ([], "<root>: must be an object, got list"),
        ({"tasks": [_task()], "extra": 1}, "extra: unknown key"),
        ({}, "tasks: is required"),
        ({"tasks": {}}, "tasks: must be a list"),
        ({"tasks": []}, "tasks: must hold at least one task"),
        ({"tasks": [_task(name=f"T{k}") for k in range(65)]}, "tasks: must hold at most 64 tasks"),
        ({"tasks": ["A"]}, "tasks[0]: must be an object, got str"),
        ({"tasks": [_task(colour="red")]}, "tasks[0].colour: unknown key"),
        ({"tasks": [{"center": [0, 0]}]}, "tasks[0].name: is required"),
        ({"tasks": [{"name": "A"}]}, "tasks[0].center: is required"),
        ({"tasks": [_task(name="  ")]}, "tasks[0].name: must be a non-empty string"),
        ({"tasks": [_task(name=3)]}, "tasks[0].name: must be a non-empty string, got 3"),
        ({"tasks": [_task(name="x" * 65)]}, "tasks[0].name: must be at most 64 characters"),
        ({"tasks": [_task(), _task()]}, "tasks[1].name: duplicate name 'A' (also tasks[0])"),
        ({"tasks": [_task(description=5)]}, "tasks[0].description: must be a string"),
        ({"tasks": [_task(description="x" * 501)]}, "tasks[0].description: must be at most 500"),
        ({"tasks": [_task(center=[0])]}, "tasks[0].center: must be a list of 2 numbers"),
        ({"tasks": [_task(center=[0, "y"])]}, "tasks[0].center[1]: must be a number"),
        ({"tasks": [_task(), _task(name="B", radius=-2)]}, "tasks[1].radius: must be >= 0, got -2"),
        ({"tasks": [_task(data=0)]}, "tasks[0].data: must be > 0, got 0"),
        ({"tasks": [_task(cycles_per_bit=-1.5)]}, "tasks[0].cycles_per_bit: must be > 0, got -1.5"),
        ({"tasks": [_task(weight=-1)]}, "tasks[0].weight: must be >= 0, got -1"),
        ({"tasks": [_task(deadline=0)]}, "tasks[0].deadline: must be > 0, got 0"),
        ({"tasks": [_task(deadline="soon")]}, "tasks[0].deadline: must be a number, got 'soon'"),
        ({"tasks": [_task(radius=True)]}, "tasks[0].radius: must be a number, got True"),
        ({"tasks": [_task(data=float("nan"))]}, "tasks[0].data: must be finite"),
        ({"tasks": [_task()], "deps": {}}, "deps: must be a list"),
        ({"tasks": [_task()], "deps": [["A"]]}, "deps[0]: must be a pair"),
        ({"tasks": [_task()], "deps": [["A", 1]]}, "deps[0][1]: must be a task name, got 1"),
        (
            {"tasks": [_task(), _task(name="B")], "deps": [["A", "B"], ["B", "A"], ["A", "Z"]]},
            "deps[2][1]: unknown task 'Z'",
        ),
        ({"tasks": [_task()], "deps": [["Q", "A"]]}, "deps[0][0]: unknown task 'Q'"),
        ({"tasks": [_task()], "deps": [["A", "A"]]}, "deps[0]: task 'A' cannot depend on itself"),
        (
            {"tasks": [_task(), _task(name="B")], "deps": [["A", "B"], ["A", "B"]]},
            "deps[1]: duplicate dependency ['A', 'B']",
        ),
        (CYCLE, "deps: cycle A -> B -> A"),
        (
            {
                "tasks": [_task(name=n) for n in "ABCD"],
                "deps": [["A", "B"], ["B", "C"], ["C", "D"], ["C", "A"]],
            },
            "deps: cycle A -> B -> C -> A",
        ),
    ],
)
def test_schema_errors(data, message):
    with pytest.raises(ValidationError) as e:
        TaskGraph.from_dict(data)
    assert str(e.value).startswith(message), str(e.value)


# ---------------------------------------------------------------------------------------------- adapter
def test_adapter_tasks_and_scenario():
    g = parse_text(EXAMPLE)
    tasks, deps = to_scenario_tasks(g)
    assert deps == ((0, 1), (0, 2), (1, 2))
    assert tasks[0].center == (20.0, 30.0) and tasks[0].radius == 5.0 and tasks[3].deadline == 40.0
    sc = build_scenario(g, n_uavs=5, rng=np.random.default_rng(3))
    assert sc.n_uavs == 5 and sc.tasks == tasks and sc.deps == deps
    assert sc.uavs == generate_scenario(np.random.default_rng(3), 5, 1).uavs  # the generator's UAV draws
    assert Scenario.from_dict(sc.to_dict()) == sc
    lap = np.diag(sc.candidate_adj.sum(1)) - sc.candidate_adj  # candidate graph connected
    assert np.linalg.eigvalsh(lap.astype(float))[1] > 1e-9


def test_adapter_given_uavs_and_formation():
    g = parse_text("A at (1, 2)")
    uavs = (UAV(pos=(0.0, 0.0)), UAV(pos=(5.0, 0.0)))
    sc = build_scenario(g, uavs=uavs)
    assert sc.uavs == uavs and sc.candidate_pairs == ((0, 1),)
    line = build_scenario(g, n_uavs=3, rng=np.random.default_rng(0), formation="line", spacing=10)
    assert [u.pos for u in line.uavs] == [(40.0, 0.0), (50.0, 0.0), (60.0, 0.0)]
    with pytest.raises(ValueError, match="rng"):
        build_scenario(g)
    with pytest.raises(ValueError, match="formation"):
        build_scenario(g, rng=np.random.default_rng(0), formation="circle")
