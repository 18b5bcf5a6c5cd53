from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import load_cases

from dualgraph.app.cli import main


def run_cli(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_scenario_command_prints_valid_json(capsys, tmp_path):
    code, out, err = run_cli(
        ["scenario", "--uavs", "4", "--tasks", "3", "--complexity", "0.5", "--seed", "1"], capsys
    )
    assert code == 0 and err == ""
    d = json.loads(out)
    assert len(d["uavs"]) == 4 and len(d["tasks"]) == 3 and len(d["deps"]) == 2  # round(0.5 * 3) = 2
    f = tmp_path / "s.json"
    code, out, _ = run_cli(["scenario", "--seed", "1", "--uavs", "4", "--tasks", "3", "-o", str(f)], capsys)
    assert code == 0 and out == "" and json.loads(f.read_text())["version"] == 1


def _case_file(tmp_path, case, drop_rates=False):
    c = dict(case)
    c.pop("expected", None)
    if drop_rates:
        c.pop("rates", None)
    f = tmp_path / "case.json"
    f.write_text(json.dumps(c))
    return f


def test_simulate_command_reproduces_golden_case(capsys, tmp_path):
    case = load_cases("timeline_cases.json")[3]
    code, out, err = run_cli(["simulate", str(_case_file(tmp_path, case))], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["outcome"]["makespan"] == pytest.approx(case["expected"]["makespan"], rel=1e-9)
    assert [t["finish"] for t in d["outcome"]["tasks"]] == pytest.approx(case["expected"]["finish"], rel=1e-9)


def test_allocate_and_simulate_without_rates(capsys, tmp_path):
    case = load_cases("allocation_cases.json")[0]
    f = _case_file(tmp_path, case, drop_rates=True)
    code, out, err = run_cli(["allocate", str(f)], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["feasible"] is True
    got = {(r["i"], r["j"]): r["rate"] for r in d["rates"]}
    for r in case["expected"]["rates"]:
        assert got[(r["i"], r["j"])] == pytest.approx(r["rate"], rel=1e-6)
    code, out, err = run_cli(["simulate", str(f)], capsys)
    assert code == 0, err
    assert "allocation" in json.loads(out)


def _data_link(case):
    """The first directed link that carries data in a case's decision."""
    for m, row in enumerate(case["decision"]["split"]):
        i = case["decision"]["assign"][m]
        for j, x in row.items():
            if int(j) != i and x > 0:
                return (i, int(j))
    raise AssertionError("no data-carrying link")


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (
            lambda c: c["scenario"]["tasks"][1].update(data=-3.0),
            "scenario.tasks[1].data: must be > 0, got -3.0",
        ),
        (lambda c: c["decision"]["assign"].__setitem__(0, 42), "decision.assign[0]"),
        (lambda c: c["rates"][0].update(rate=-1.0), "rates[0].rate: must be > 0"),
        (lambda c: c.pop("decision"), "decision: is required"),
        (
            lambda c: c.update(rates=[r for r in c["rates"] if (r["i"], r["j"]) != _data_link(c)]),
            "rates: missing",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, mutate, needle):
    case = json.loads(json.dumps(load_cases("timeline_cases.json")[1]))
    mutate(case)
    f = _case_file(tmp_path, case)
    code, out, err = run_cli(["simulate", str(f)], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_bad_file_and_arguments(capsys, tmp_path):
    code, _, err = run_cli(["simulate", str(tmp_path / "nope.json")], capsys)
    assert code == 2 and "no such file" in err and err.count("\n") == 1
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = run_cli(["allocate", str(bad)], capsys)
    assert code == 2 and "invalid JSON" in err
    code, _, err = run_cli(["scenario", "--complexity", "2"], capsys)
    assert code == 2 and "--complexity" in err
    code, _, err = run_cli(["allocate", str(bad), "--method", "magic"], capsys)
    assert code == 2 and err.count("\n") == 1 and "magic" in err


def test_module_entry_point(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "dualgraph", "scenario", "--tasks", "2", "--seed", "3"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0 and json.loads(p.stdout)["version"] == 1
    p = subprocess.run(
        [sys.executable, "-m", "dualgraph", "simulate", "x.json"], capture_output=True, text=True
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr


def test_solve_and_nl2graph_are_wired(capsys, tmp_path):
    code, _, _ = run_cli(["scenario", "--tasks", "3", "--seed", "2", "-o", str(tmp_path / "s.json")], capsys)
    assert code == 0
    code, out, err = run_cli(["solve", str(tmp_path / "s.json"), "--method", "greedy"], capsys)
    assert code == 0, err
    line = json.loads(out.strip().splitlines()[0])
    assert set(line) >= {"decision", "rates", "outcome"} and len(line["decision"]["assign"]) == 3
    code, out, err = run_cli(["nl2graph", "survey A at (20, 30); then B at (50, 60)"], capsys)
    assert code == 0 and json.loads(out)["deps"] == [["A", "B"]]
    code, out, err = run_cli(["nl2graph", "A at (1, 2) after Q"], capsys)
    assert code == 2 and "unknown task 'Q'" in err and err.count("\n") == 1


def test_solve_replan_runs_the_episode_like_the_harness(capsys, tmp_path):
    """``solve --replan``: the first epoch's decision, the whole episode's outcome with reconfigurations, the
    same makespan as the evaluation harness's episode of the same method on the same scenario."""
    from dualgraph.baselines import make_method
    from dualgraph.evaluation import run_episode
    from dualgraph.physics.scenario import load_scenario

    path = tmp_path / "s.json"
    code, _, _ = run_cli(
        ["scenario", "--tasks", "5", "--complexity", "0.5", "--seed", "4", "-o", str(path)], capsys
    )
    assert code == 0
    code, out, err = run_cli(["solve", str(path), "--method", "heft", "--replan"], capsys)
    assert code == 0, err
    line = json.loads(out)
    rec = run_episode(make_method("heft"), load_scenario(str(path)), reconfigure=True)
    assert line["outcome"]["reconfigurations"] == rec.reconfigurations
    assert line["outcome"]["makespan"] == pytest.approx(rec.makespan, abs=1e-12)
    code, out1, _ = run_cli(["solve", str(path), "--method", "heft"], capsys)
    once = json.loads(out1)
    assert once["decision"] == line["decision"]  # the first epoch is the t = 0 decision
    assert "reconfigurations" not in once["outcome"]


def test_solve_device_cuda_without_gpu_is_a_clean_error(capsys, tmp_path):
    from pathlib import Path

    import torch

    if torch.cuda.is_available():
        pytest.skip("the error exists only without a GPU")
    ckpt = str(Path(__file__).resolve().parents[1] / "checkpoints" / "default.pt")
    path = tmp_path / "s.json"
    assert run_cli(["scenario", "--tasks", "2", "--seed", "1", "-o", str(path)], capsys)[0] == 0
    code, _, err = run_cli(
        [
            "solve",
            str(path),
            "--method",
            "policy",
            "--checkpoint",
            ckpt,
            "--device",
            "cuda",
        ],
        capsys,
    )
    assert code == 2 and err.startswith("error: --device:") and err.count("\n") == 1


def test_solve_policy_plan_auto_is_rollout_once_and_epoch_with_replan(capsys, tmp_path):
    """``solve --method policy``: ``--plan auto`` (default) decides once at t = 0 with ``plan="rollout"`` and
    re-decides with ``plan="epoch"`` under ``--replan``; ``--plan epoch`` is the paper's decision."""
    from pathlib import Path

    from dualgraph.nn.method import PolicyMethod
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import load_scenario

    ckpt = str(Path(__file__).resolve().parents[1] / "checkpoints" / "default.pt")
    path = tmp_path / "s.json"
    args = ["scenario", "--tasks", "6", "--complexity", "0.6", "--seed", "3", "-o", str(path)]
    assert run_cli(args, capsys)[0] == 0
    sc = load_scenario(str(path))
    want = {p: PolicyMethod.from_checkpoint(ckpt, plan=p).decide(sc) for p in ("epoch", "rollout")}
    assert want["epoch"] != want["rollout"]  # on this scenario the compiled plan is better
    base = ["solve", str(path), "--method", "policy", "--checkpoint", ckpt]
    for extra, plan in (([], "rollout"), (["--plan", "epoch"], "epoch"), (["--plan", "rollout"], "rollout")):
        code, out, err = run_cli(base + extra, capsys)
        assert code == 0, err
        assert Decision.from_dict(json.loads(out)["decision"], sc) == want[plan]
    code, out, err = run_cli(base + ["--replan"], capsys)
    assert code == 0, err
    assert Decision.from_dict(json.loads(out)["decision"], sc) == want["epoch"]
