"""scripts/bench_dense.py: a table row per size from the shipped checkpoint, and bad input in one line and
exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import load_script

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = str(ROOT / "checkpoints" / "default.pt")


def _module():
    return load_script("bench_dense")


def test_bench_dense_prints_one_row_per_size(capsys):
    mod = _module()
    argv = ["--checkpoint", SHIPPED, "--sizes", "2x2,3x1", "--scenarios", "1", "--repeats", "1"]
    assert mod.main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[2].startswith("| 2 x 2 |") and lines[3].startswith("| 3 x 1 |")
    assert all(float(v) > 0 for v in lines[2].strip("| ").split(" | ")[1:])


@pytest.mark.parametrize(
    "argv, field",
    [(["--sizes", "5x"], "--sizes"), (["--sizes", "0x3"], "--sizes"), (["--repeats", "0"], "--repeats"),
     (["--checkpoint", "/nonexistent/x.pt"], "--checkpoint")],
)  # fmt: skip
def test_bench_dense_bad_input_is_one_line_and_exit_2(argv, field, capsys):
    mod = _module()
    assert mod.main(["--checkpoint", SHIPPED, *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(field)
