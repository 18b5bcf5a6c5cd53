"""scripts/bench_quality_time.py's paired target lines (``--targets``): the differences it prints are the
paired differences of the rows it reads, and it compares only scenarios both methods ran."""

from __future__ import annotations

from conftest import load_script


def _module():
    return load_script("bench_quality_time")


def _row(method, budget, seed, span, cpu):
    return {"group": "5x1-6", "method": method, "budget": budget, "seed": str(seed), "makespan": str(span),
            "cpu_time": str(cpu)}  # fmt: skip  # as csv.DictReader gives them


def test_targets_are_the_paired_differences():
    mod = _module()
    rows = [
        _row("local_search", "default", 1, 10.0, 0.002),
        _row("local_search", "default", 2, 20.0, 0.004),
        _row("learned", "50", 1, 9.0, 0.001),
        _row("learned", "50", 2, 19.0, 0.002),
        _row("learned", "50", 3, 1.0, 0.002),  # no local_search row: left out of the pairs
        _row("heft_all", "", 1, 10.0, 0.001),
        _row("heft_all", "", 2, 20.0, 0.001),
        _row("policy_k1", "", 1, 11.0, 0.001),
        _row("policy_k1", "", 2, 22.0, 0.001),
    ]
    lines = mod.targets(rows).splitlines()
    learned = next(x for x in lines if x.startswith("5x1-6 learned 50"))
    assert "s: -1.000 ± 0.000 (n=2)" in learned  # both pairs 1 s shorter
    assert "cpu 1.5 vs 3.0 ms (0.50x)" in learned
    assert "policy_k1 - heft_all 5x1-6 %: +10.000 ± 0.000 (n=2)" in lines
    assert mod.parse_groups("5x1-6:60,20x50:6") == [
        ("5x1-6", 5, (1, 2, 3, 4, 5, 6), 60),
        ("20x50", 20, (50,), 6),
    ]


def test_bad_input_is_exit_2_and_one_line(tmp_path, capsys):
    mod = _module()
    cases = [
        (["--groups", "7x3:2"], "--groups"),
        (["--groups", "5x1-6"], "--groups"),
        (["--groups", "5x1-6:0"], "--groups"),
        (["--plot", "--out", str(tmp_path)], "no summary.csv"),
        (["--targets", "--out", str(tmp_path)], "no episodes.csv"),
        (["--checkpoint", str(tmp_path / "none.pt"), "--groups", "5x1-6:1"], "checkpoint"),
    ]
    for argv, field in cases:
        assert mod.main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and field in err[0], (argv, err)
