from __future__ import annotations

import argparse
import dataclasses
import json
import math

import pytest

from dualgraph.app.solve import add_solve_parser
from dualgraph.baselines import Greedy, make_method
from dualgraph.evaluation import (
    METRICS,
    TEST_SEEDS,
    TRAIN_SEED_LIMIT,
    EpisodeRecord,
    aggregate,
    eval_seeds,
    evaluate,
    mean_ci,
    read_records,
    scenario_for_seed,
    solve_files,
    write_csv,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline.simulate import parse_rates, simulate


def test_test_seeds_are_disjoint_from_training_seeds():
    assert len(TEST_SEEDS) == 100 and len(set(TEST_SEEDS)) == 100
    assert min(TEST_SEEDS) >= TRAIN_SEED_LIMIT
    assert eval_seeds(3, start=5) == (10_000_005, 10_000_006, 10_000_007)
    assert scenario_for_seed(TEST_SEEDS[0], 5, 4, 0.3) == scenario_for_seed(TEST_SEEDS[0], 5, 4, 0.3)


def test_mean_ci_hand_example():
    mean, half = mean_ci([1.0, 2.0, 3.0, 4.0])
    # s = sqrt(5/3), t_{0.975, 3} = 3.182446305284263
    assert mean == 2.5
    assert half == pytest.approx(3.182446305284263 * math.sqrt(5.0 / 3.0) / 2.0, rel=1e-12)
    assert math.isnan(mean_ci([3.0])[1]) and mean_ci([3.0])[0] == 3.0
    assert mean_ci([2.0, 2.0, 2.0]) == (2.0, 0.0)


def test_aggregate_groups_and_bounds():
    rows = [{"method": "a", "x": v} for v in (1.0, 2.0, 3.0, 4.0)] + [{"method": "b", "x": 5.0}] * 2
    agg = aggregate(rows, by=("method",), metrics=("x",))
    assert [r["method"] for r in agg] == ["a", "b"] and [r["n"] for r in agg] == [4, 2]
    a = agg[0]
    assert a["x_mean"] == 2.5 and a["x_lo"] == pytest.approx(2.5 - a["x_ci"]) and a["x_hi"] > a["x_mean"]
    assert agg[1]["x_ci"] == 0.0


@pytest.fixture(scope="module")
def records():
    methods = {
        "greedy": Greedy(rates="estimate"),
        "nearest": make_method("nearest"),
        "rnd": make_method("random"),
    }
    return evaluate(methods, seeds=eval_seeds(3), n_tasks=[2, 4], complexity=0.5)


def test_evaluate_through_env_records(records):
    assert len(records) == 2 * 3 * 3
    assert [r.method for r in records[:3]] == ["greedy", "nearest", "rnd"]
    for r in records:
        assert 0 <= r.n_success <= r.n_tasks and r.makespan > 0 and r.mean_completion <= r.makespan
        assert 0.0 <= r.comm_utilisation <= 1.0 + 1e-9 and 0.0 <= r.split_ratio <= 1.0
        assert r.queue_length >= 0 and r.decision_time >= 0 and r.n_decisions == r.reconfigurations + 1
        assert 1 <= r.n_decisions <= r.n_tasks and 0 <= r.plan_changes <= r.reconfigurations
        assert r.reward == pytest.approx(r.objective) and r.reconfigure and r.complexity == 0.5
    agg = aggregate(records)
    assert len(agg) == 3 * 2 and all(row["n"] == 3 for row in agg)
    assert {f"{m}_mean" for m in METRICS} <= set(agg[0])


def test_env_without_reconfiguration_equals_direct_simulation():
    methods = {"greedy": Greedy(rates="estimate"), "resource": make_method("resource")}
    kw = {"seeds": eval_seeds(4), "n_tasks": 5, "complexity": 0.7, "reconfigure": False}
    via_env = evaluate(methods, through_env=True, **kw)
    direct = evaluate(methods, through_env=False, **kw)
    for a, b in zip(via_env, direct, strict=True):
        da, db = dataclasses.asdict(a), dataclasses.asdict(b)
        da.pop("decision_time"), db.pop("decision_time")
        assert da == db


def test_csv_round_trip(tmp_path, records):
    path = tmp_path / "records.csv"
    write_csv(records, str(path))
    assert read_records(str(path)) == records
    write_csv(aggregate(records), str(tmp_path / "agg.csv"))
    assert (tmp_path / "agg.csv").read_text().startswith("method,n_uavs,n_tasks,complexity,reconfigure,n,")


def test_oracle_evaluates_at_least_as_well_as_greedy():
    kw = {"seeds": eval_seeds(3), "n_tasks": 4, "through_env": False}
    rec = evaluate(["greedy", "oracle"], **kw)
    for g, o in zip(rec[::2], rec[1::2], strict=True):
        assert (g.method, o.method) == ("greedy", "oracle") and o.objective >= g.objective - 1e-12


def _solve_args(argv):
    p = argparse.ArgumentParser()
    add_solve_parser(p.add_subparsers(dest="command"))
    return p.parse_args(argv)


def test_solve_command_prints_json_lines(tmp_path, capsys):
    paths = []
    for k in range(2):
        sc = scenario_for_seed(TEST_SEEDS[k], 5, 3 + k, 0.5)
        path = tmp_path / f"s{k}.json"
        path.write_text(json.dumps(sc.to_dict() if k == 0 else {"scenario": sc.to_dict()}))
        paths.append(str(path))
    for method in ("greedy", "random", "oracle"):
        args = _solve_args(["solve", *paths, "--method", method])
        assert args.func(args) is None
        lines = capsys.readouterr().out.strip().splitlines()
        assert len(lines) == 2
        for path, line in zip(paths, lines, strict=True):
            d = json.loads(line)
            raw = json.loads(open(path).read())
            sc = Scenario.from_dict(raw.get("scenario", raw))
            dec = Decision.from_dict(d["decision"], sc)
            rates = parse_rates(d["rates"], sc.n_uavs)
            assert d["method"] == method and d["file"] == path
            assert d["outcome"]["makespan"] == pytest.approx(
                simulate(sc, dec, rates=rates).makespan, rel=1e-12
            )


def test_solve_files_errors_name_the_file(tmp_path):
    with pytest.raises(ValidationError, match="missing.json"):
        solve_files([str(tmp_path / "missing.json")], "greedy")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"version": 1, "uavs": [], "tasks": [], "deps": [], "links": [], "params": {}}))
    with pytest.raises(ValidationError, match="bad.json"):
        solve_files([str(bad)], "nearest")


def test_record_fields_are_typed():
    fields = {f.name: f.type for f in dataclasses.fields(EpisodeRecord)}
    assert fields["method"] == "str" and fields["n_success"] == "int" and fields["reconfigure"] == "bool"
