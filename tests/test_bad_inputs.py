"""Bad inputs, one test per class of issue 12: each ends in exit code 2 and one stderr line naming the field
or file (the command line, run in-process), or a ValueError / TypeError naming the field (the APIs).

Classes: 1 unreadable files, 2 huge or deep JSON, 3 values that overflow (bounded fields, strict JSON out),
4 argument errors, 5 a closed stdout, 6 checkpoints, 7 API edges, 11 unknown and duplicate keys; and the
newcomer's path (a bare scenario, ``solve --emit-case``, ``--help``).
"""

from __future__ import annotations

import io
import json
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import load_cases
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dualgraph.app.cli import main
from dualgraph.app.errors import CLIError
from dualgraph.app.output import BROKEN_PIPE_EXIT, to_json
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.jsonio import MAX_JSON_DEPTH, MAX_JSON_INT_DIGITS, parse_json
from dualgraph.physics.scenario import FIELD_RANGES, Scenario

CHECKPOINT = Path(__file__).parent.parent / "checkpoints" / "default.pt"
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def run(argv, capsys):
    """``main(argv)`` in-process: (exit code, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_user_error(code, out, err, *needles):
    """Exit 2, nothing on stdout, exactly one stderr line holding every needle, no traceback."""
    assert code == 2, err
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert str(n) in err, (n, err)


def _scenario(seed=0, n=4, m=5):
    return generate_scenario(np.random.default_rng(seed), n, m, 0.5).to_dict()


def _decision(sd):
    m = len(sd["tasks"])
    return {"assign": [0] * m, "topology": [], "split": [{"0": 1.0} for _ in range(m)]}


_SD_TEXT = json.dumps(_scenario())


@pytest.fixture
def scen_file(tmp_path):
    f = tmp_path / "scen.json"
    f.write_text(json.dumps(_scenario()))
    return f


# ---------------------------------------------------------------------------------------------- 1 unreadable
@pytest.mark.parametrize("kind", ["binary", "utf16", "directory", "latin1"])
@pytest.mark.parametrize("command", ["simulate", "allocate", "solve", "--checkpoint"])
def test_unreadable_files_name_the_file(tmp_path, capsys, scen_file, kind, command):
    case = {"scenario": _scenario(), "decision": _decision(_scenario())}
    if kind == "directory":
        path = tmp_path
    else:
        path = tmp_path / f"{kind}.json"
        data = {
            "binary": bytes(range(256)) * 3,
            "utf16": json.dumps(case).encode("utf-16"),
            "latin1": b'{"scenario": "\xe9"}',
        }[kind]
        path.write_bytes(data)
    argv = (
        ["solve", scen_file, "--method", "policy", "--checkpoint", path]
        if command == "--checkpoint"
        else [command, path]
    )
    code, out, err = run(argv, capsys)
    reason = {"binary": "not UTF-8", "utf16": "UTF-16", "directory": "is a directory", "latin1": "not UTF-8"}[
        kind
    ]
    if command == "--checkpoint" and kind != "directory":
        reason = "not a torch checkpoint"
    assert_user_error(code, out, err, str(path), reason)


@FAST
@given(data=st.binary(min_size=0, max_size=300))
def test_random_bytes_as_a_scenario_file(data):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "s.json")
        with open(path, "wb") as fh:
            fh.write(data)
        out, err = io.StringIO(), io.StringIO()
        sys_out, sys_err = sys.stdout, sys.stderr
        sys.stdout, sys.stderr = out, err
        try:
            code = main(["solve", path])
        finally:
            sys.stdout, sys.stderr = sys_out, sys_err
        assert_user_error(code, out.getvalue(), err.getvalue(), path)


# ---------------------------------------------------------------------------------------------- 2 huge / deep
@FAST
@given(depth=st.integers(MAX_JSON_DEPTH + 1, 20_000), opener=st.sampled_from(["[", '{"a": ']))
def test_deep_json_is_one_named_error(depth, opener):
    closer = "]" if opener == "[" else "}"
    text = opener * depth + "1" + closer * depth
    with pytest.raises(ValidationError, match=f"f.json: JSON nested deeper than {MAX_JSON_DEPTH}"):
        parse_json(text, "f.json")


@FAST
@given(digits=st.integers(MAX_JSON_INT_DIGITS + 1, 6000), sign=st.sampled_from(["", "-"]))
def test_huge_integers_in_files_and_from_dict(tmp_path, capsys, digits, sign):
    sd = _scenario()
    text = json.dumps(sd).replace('"kappa": ', f'"kappa": {sign}1{"0" * (digits - 1)}, "k": ', 1)
    text = text.replace(', "k": ', ', "zz": ', 1)
    f = tmp_path / "big.json"
    f.write_text(text)
    code, out, err = run(["solve", f], capsys)
    assert_user_error(code, out, err, str(f), f"integer of {digits} digits")
    sd["uavs"][0]["kappa"] = (-1 if sign else 1) * 10**digits  # beyond the float range (and str()'s limit)
    with pytest.raises(ValidationError, match=r"uavs\[0\]\.kappa: must be finite"):
        Scenario.from_dict(sd)


def test_json_limits_accept_what_the_formats_need():
    assert parse_json("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH, "x") is not None
    assert parse_json("1" * MAX_JSON_INT_DIGITS, "x") == int("1" * MAX_JSON_INT_DIGITS)
    assert parse_json('{"s": "[[[[ {{{{ \\" [[[["}' + " " * 10, "x") == {"s": '[[[[ {{{{ " [[[['}
    for text, reason in (
        ("[NaN]", "NaN is not JSON"),
        ("[1e999]", "overflows a float"),
        ("[Infinity]", "Infinity"),
    ):
        with pytest.raises(ValidationError, match=reason):
            parse_json(text, "x")


# ---------------------------------------------------------------------------------------------- 3 overflow
_NUMERIC = [("uavs", k) for k in ("sense_rate", "p_max", "b_max", "cpu_freq", "kappa", "v_max", "a_max")]
_NUMERIC += [("tasks", k) for k in ("radius", "data", "cycles_per_bit", "weight", "deadline")]
_NUMERIC += [("links", "gain"), ("links", "los"), ("params", "N0"), ("params", "R_min")]
_BAD_VALUES = st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 1e-308, 10**400])


@FAST
@given(where=st.sampled_from(_NUMERIC), value=_BAD_VALUES, k=st.integers(0, 2))
def test_out_of_range_or_non_finite_fields_are_named(where, value, k):
    """A field is rejected, by name, exactly when it is not a finite number in its documented range."""
    group, key = where
    sd = json.loads(_SD_TEXT)
    if group == "params":
        sd["params"][key] = value
        field = f"params.{key}"
    else:
        sd[group][k][key] = value
        field = f"{group}[{k}].{key}"
    gt, ge, le = FIELD_RANGES[key]
    x = float(value) if abs(value) < 10**309 else float("inf")
    valid = x == x and (gt is None or x > gt) and (ge is None or x >= ge) and x <= le
    if valid:  # e.g. weight = 1e-308 (weights may be 0): accepted
        Scenario.from_dict(sd)
        return
    with pytest.raises(ValidationError) as e:
        Scenario.from_dict(sd)
    assert e.value.field == field and "must be" in e.value.reason


def test_the_issue_overflow_inputs_exit_2_naming_the_field(tmp_path, capsys):
    for group, key, value in (("uavs", "kappa", 1e308), ("tasks", "data", 1e308), ("uavs", "p_max", 1e308)):
        sd = _scenario()
        sd[group][0][key] = value
        f = tmp_path / f"{key}.json"
        f.write_text(json.dumps({"scenario": sd, "decision": _decision(sd)}))
        for cmd in ("simulate", "allocate"):
            assert_user_error(*run([cmd, f], capsys), str(f), f"scenario.{group}[0].{key}", "<= 1e+06")
        assert_user_error(*run(["solve", f], capsys), f"{group}[0].{key}")
    sd = _scenario()
    sd["links"][0]["gain"], sd["params"]["R_min"] = 1e308, 1e6
    f = tmp_path / "gain.json"
    f.write_text(json.dumps(sd))
    assert_user_error(*run(["solve", f], capsys), "links[0].gain")


def test_a_non_finite_result_is_an_error_naming_the_quantity(tmp_path, capsys):
    # every field in range, but 2^(R_min / b) overflows for R_min = 1e3 Mbit/s over B_max = 1e-6 MHz
    sd = _scenario()
    for u in sd["uavs"]:
        u["b_max"] = u["p_max"] = FIELD_RANGES["b_max"][1]
    sd["params"]["R_min"] = FIELD_RANGES["R_min"][2]
    f = tmp_path / "extreme.json"
    f.write_text(json.dumps(sd))
    code, out, err = run(["allocate", f, "--method", "greedy"], capsys)
    assert_user_error(code, out, err, str(f), "min_power.", "not finite")
    with pytest.raises(CLIError, match=r"a\[1\]\.b: the result is not finite \(nan\)"):
        to_json({"a": [1.0, {"b": float("nan")}]})
    assert to_json({"a": [1.0, 2]}) == '{"a": [1.0, 2]}'


def test_env_rejects_overflowing_scenarios():
    from dualgraph.env import UAVTaskAllocationEnv

    sd = _scenario()
    sd["uavs"][0]["kappa"] = 1e308
    with pytest.raises(ValueError, match=r"scenario: uavs\[0\]\.kappa"):
        UAVTaskAllocationEnv(sd)
    env = UAVTaskAllocationEnv(n_uavs=4, n_tasks=5)
    with pytest.raises(ValueError, match=r"options\['scenario'\]: uavs\[0\]\.kappa"):
        env.reset(options={"scenario": sd})


# ---------------------------------------------------------------------------------------------- 4 arguments
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["solve", "{m7}", "--method", "oracle"], "M <= 6"),
        (["solve", "{scen}", "--method", "oracle", "--jobs", "0"], "--jobs"),
        (["scenario", "--seed", "-1"], "--seed"),
        (["scenario", "-o", "{tmp}/missing/x.json"], "no such folder"),
        (["scenario", "-o", "{tmp}"], "is a directory"),
        (["scenario", "--uavs", "1000000"], "--uavs"),
        (["solve", "{scen}", "--method", "policy", "--checkpoint", "{ck}", "--k", "0"], "--k"),
        (["solve", "{scen}", "--method", "policy", "--checkpoint", "{ck}", "--k", "-2"], "--k"),
        (["nl2graph", "A at (1, 2)", "--timeout", "inf", "--base-url", "http://127.0.0.1:9"], "--timeout"),
        (["nl2graph", "A at (1, 2)", "--timeout", "nan", "--base-url", "http://127.0.0.1:9"], "--timeout"),
        (["solve", "{scen}", "--emit-case", "--replan"], "--emit-case"),
    ],
)
def test_argument_errors(tmp_path, capsys, scen_file, args, needle):
    m7 = tmp_path / "m7.json"
    m7.write_text(json.dumps(_scenario(1, 3, 7)))
    fill = {"m7": m7, "scen": scen_file, "tmp": tmp_path, "ck": CHECKPOINT}
    assert_user_error(*run([a.format(**fill) for a in args], capsys), needle)


# ---------------------------------------------------------------------------------------------- 5 stdout
class _ClosedPipe(io.StringIO):
    def write(self, s):
        raise BrokenPipeError(32, "Broken pipe")


def test_broken_pipe_exits_quietly_in_process(monkeypatch, capsys, scen_file):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["solve", str(scen_file), str(scen_file)]) == BROKEN_PIPE_EXIT
    assert main(["scenario"]) == BROKEN_PIPE_EXIT
    assert capsys.readouterr().err == ""


def test_broken_pipe_exits_quietly_through_a_real_pipe():
    """The reader closes after one byte, as ``| head -c 1`` does; the output (~370 kB) outgrows the pipe."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "dualgraph", "scenario", "--uavs", "100", "--tasks", "100"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout.read(1) == b"{"
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert err == "" and proc.returncode == BROKEN_PIPE_EXIT


# ---------------------------------------------------------------------------------------------- 6 checkpoints
@pytest.fixture(scope="module")
def bad_checkpoints(tmp_path_factory):
    import torch

    d = tmp_path_factory.mktemp("ck")
    good = CHECKPOINT.read_bytes()
    ck = torch.load(CHECKPOINT, weights_only=True)
    files = {
        "truncated": (good[: len(good) // 2], "not a readable torch checkpoint"),
        "empty": (b"", "empty file"),
        "text": (b"a text file\n", "not a torch checkpoint"),
        "malicious": (pickle.dumps(os.system), "refused"),
    }
    out = {}
    for name, (data, reason) in files.items():
        (d / f"{name}.pt").write_bytes(data)
        out[name] = (d / f"{name}.pt", reason)
    variants = {
        "wrong_config": ({**ck, "policy_config": {**ck["policy_config"], "bogus": 1}}, "policy_config"),
        "wrong_shapes": (
            {**ck, "model": {**ck["model"], "encoder.type_uav": torch.zeros(3)}},
            "do not fit the architecture",
        ),
        "nan": (
            {
                **ck,
                "model": {
                    k: torch.full_like(v, float("nan")) if v.is_floating_point() else v
                    for k, v in ck["model"].items()
                },
            },
            "non-finite weights",
        ),
        "a_list": ([1, 2, 3], "expected a dict"),
        "no_model": ({"policy_config": ck["policy_config"]}, "missing key 'model'"),
    }
    for name, (obj, reason) in variants.items():
        torch.save(obj, d / f"{name}.pt")
        out[name] = (d / f"{name}.pt", reason)
    return out


@pytest.mark.parametrize(
    "kind",
    ["truncated", "empty", "text", "malicious", "wrong_config", "wrong_shapes", "nan", "a_list", "no_model"],
)
def test_bad_checkpoints_are_one_line_naming_the_file(capsys, scen_file, bad_checkpoints, kind):
    path, reason = bad_checkpoints[kind]
    code, out, err = run(["solve", scen_file, "--method", "policy", "--checkpoint", path], capsys)
    assert_user_error(code, out, err, str(path), reason)


def test_training_checkpoint_loader_names_the_file(bad_checkpoints):
    from dualgraph.rl.checkpoint import CheckpointError, load_checkpoint

    for kind in ("truncated", "nan", "no_model"):
        path, _ = bad_checkpoints[kind]
        with pytest.raises(CheckpointError, match=str(path)):
            load_checkpoint(str(path))
    assert load_checkpoint(str(CHECKPOINT))["stage"]


# ---------------------------------------------------------------------------------------------- 7 API edges
def _api_cases():
    from dualgraph.env import UAVTaskAllocationEnv
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.decision import Decision, local_decision
    from dualgraph.physics.timeline.simulate import simulate

    sd = _scenario()
    sc = Scenario.from_dict(sd)
    lk = sc.candidate_pairs[0]
    dec = Decision((lk[0],) * 5, (lk,), tuple(((lk[0], 0.5), (lk[1], 0.5)) for _ in range(5)))
    env = UAVTaskAllocationEnv(n_uavs=3, n_tasks=2)

    def step_with(assign=None, split=None):
        env.reset(seed=0)
        n = env.scenario.n_tasks
        env.step_decision(Decision(assign or (0,) * n, (), split or (((0, 1.0),),) * n))

    def split_key(key):
        d = {"assign": [0] * 5, "topology": [], "split": [{key: 1.0}] + [{"0": 1.0}] * 4}
        return lambda: Decision.from_dict(d, sc)

    far = Decision((9, 0, 0, 0, 0), (), tuple(((0, 1.0),) for _ in range(5)))
    return [
        ("allocate out of range", lambda: allocate(sc, far), r"decision\.assign\[0\]: must be < 4"),
        (
            "simulate rates list",
            lambda: simulate(sc, local_decision(sc, [0] * 5), rates=[1, 2]),
            "rates: must be a mapping",
        ),
        ("rates True", lambda: simulate(sc, dec, rates={lk: True, lk[::-1]: True}), r"rates\[\(\d, \d\)\]"),
        (
            "version true",
            lambda: Scenario.from_dict({**sd, "version": True}),
            "version: must be the integer 1",
        ),
        ("version 1.0", lambda: Scenario.from_dict({**sd, "version": 1.0}), "version"),
        *[
            (f"split key {k!r}", split_key(k), r"split\[0\]: key")
            for k in ("0.7", "٠", "00", "+0", " 0", "0_0")
        ],
        ("options list", lambda: env.reset(options=["x"]), "options: must be a dict"),
        ("options str", lambda: env.reset(options="x"), "options: must be a dict"),
        ("options unknown", lambda: env.reset(options={"scenaro": 1}), "options: unknown keys 'scenaro'"),
        (
            "options missing file",
            lambda: env.reset(options={"scenario": "/nonexistent/s.json"}),
            "options.*no such file",
        ),
        ("None rows", lambda: step_with(split=(None, None)), r"decision\.split\[0\]"),
        ("None assign", lambda: step_with(assign=(None, None)), r"decision\.assign\[0\]"),
        (
            "not a Decision",
            lambda: (env.reset(seed=0), env.step_decision({"assign": [0]})),
            "decision: must be a Decision",
        ),
        ("omega2 nan", lambda: UAVTaskAllocationEnv(n_uavs=3, omega2=float("nan")), "omega2"),
        ("omega1 inf", lambda: UAVTaskAllocationEnv(n_uavs=3, omega1=float("inf")), "omega1"),
    ]


def test_api_edges_raise_naming_the_field():
    for _name, fn, pattern in _api_cases():
        with pytest.raises((ValueError, TypeError), match=pattern):
            fn()


def test_numpy_rates_are_accepted_as_their_values():
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.timeline.simulate import simulate

    sc = Scenario.from_dict(_scenario())
    lk = sc.candidate_pairs[0]
    dec = Decision((lk[0],) * 5, (lk,), tuple(((lk[0], 0.5), (lk[1], 0.5)) for _ in range(5)))
    plain = simulate(sc, dec, rates={lk: 5.0, lk[::-1]: 5.0})
    f32 = simulate(sc, dec, rates={lk: np.float32(5.0), lk[::-1]: np.float64(5.0)})
    assert f32.to_dict() == plain.to_dict()


# ---------------------------------------------------------------------------------------------- 11 keys
_OBJECTS = ["", "uavs[1]", "tasks[0]", "links[0]", "params"]


@FAST
@given(where=st.sampled_from(_OBJECTS), key=st.text(min_size=1, max_size=12))
def test_unknown_keys_are_named(where, key):
    sd = json.loads(_SD_TEXT)
    obj = sd if not where else sd["params"] if where == "params" else sd[where[:-3]][int(where[-2])]
    if key in obj:
        return
    obj[key] = 1.0
    with pytest.raises(ValidationError) as e:
        Scenario.from_dict(sd)
    assert e.value.field == (f"{where}.{key}" if where else key) and "unknown key" in e.value.reason


def test_unknown_and_duplicate_keys_in_files(tmp_path, capsys):
    sd = _scenario()
    case = {"scenario": sd, "decision": _decision(sd)}
    for name, text, needle in (
        ("case", json.dumps({**case, "expected": 1}), "expected: unknown key"),
        (
            "decision",
            json.dumps({**case, "decision": {**case["decision"], "x": 1}}),
            "decision.x: unknown key",
        ),
        ("dup", json.dumps(case).replace('"data": ', '"data": 5, "data": ', 1), "duplicate key 'data'"),
    ):
        f = tmp_path / f"{name}.json"
        f.write_text(text)
        assert_user_error(*run(["simulate", f], capsys), str(f), needle)
        if name in ("case", "dup"):
            assert_user_error(*run(["solve", f], capsys), str(f), needle)


def test_committed_fixtures_hold_no_unknown_keys():
    for name in ("allocation_cases.json", "timeline_cases.json"):
        for case in load_cases(name):
            Scenario.from_dict(case["scenario"])


# ---------------------------------------------------------------------------------------------- newcomer
def test_bare_scenario_says_how_to_make_a_case_and_emit_case_round_trips(tmp_path, capsys, scen_file):
    code, out, err = run(["allocate", scen_file], capsys)
    assert_user_error(code, out, err, str(scen_file), "--method NAME", "--emit-case")
    code, out, err = run(["solve", scen_file, "--method", "heft"], capsys)
    assert code == 0, err
    solved = json.loads(out)
    code, out, err = run(["solve", scen_file, "--method", "heft", "--emit-case"], capsys)
    assert code == 0, err
    case = json.loads(out)
    assert set(case) == {"scenario", "decision", "rates"} and case["decision"] == solved["decision"]
    f = tmp_path / "case.json"
    f.write_text(out)
    code, out, err = run(["simulate", f], capsys)
    assert code == 0, err
    assert json.loads(out)["outcome"] == solved["outcome"]
    code, out, err = run(["simulate", scen_file, "--method", "heft"], capsys)
    assert code == 0, err
    decided = json.loads(out)
    assert decided["decision"] == solved["decision"] and decided["outcome"] == solved["outcome"]
    code, out, err = run(["allocate", scen_file, "--method", "heft"], capsys)
    assert code == 0 and json.loads(out)["rates"] == solved["rates"]


def test_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for cmd in ("scenario", "allocate", "simulate", "solve", "nl2graph"):
        assert cmd in text
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = capsys.readouterr().out
    assert "once at t = 0" in text and "--replan" in text and "policy" in text
