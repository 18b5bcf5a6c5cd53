"""Benchmark of the policy's assignment logits on one observation: the compiled dense kernel
(``dualgraph.nn.dense``) in float32 (its default) and float64, against the traced torch forward (the
observation's tensors plus ``nn.search.traced_assign_logits``), measured in the same run (one core).

Prints, per size, the median over repeats of the mean ms per call over the scenarios (test seeds
``10_000_000 + k``, complexity 0.3, t = 0), and the ratios against the traced forward and the float64
kernel.

Usage::

    python scripts/bench_dense.py                     # 5 x 6, 10 x 20, 20 x 50; about 5 s
    python scripts/bench_dense.py --sizes 5x6 --repeats 9 --scenarios 20
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import torch  # noqa: E402

from dualgraph.env.observation import build_observation, obs_static  # noqa: E402
from dualgraph.evaluation.seeds import scenario_for_seed  # noqa: E402
from dualgraph.nn.checkpoint import CheckpointError  # noqa: E402
from dualgraph.nn.dense import DenseAssign  # noqa: E402
from dualgraph.nn.policy import DualGraphPolicy, obs_to_batch  # noqa: E402
from dualgraph.nn.search import traced_assign_logits  # noqa: E402
from dualgraph.physics.timeline import Timeline  # noqa: E402


def per_call_ms(fn, items, repeats: int) -> float:
    """Median over ``repeats`` of the mean ms per call of ``fn(item)`` over ``items`` (after a warm pass)."""
    for it in items:
        fn(it)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        ts.append((time.perf_counter() - t0) / len(items) * 1e3)
    return statistics.median(ts)


def parse_sizes(text: str) -> list[tuple[int, int]]:
    """``"5x6,20x50"`` → ``[(5, 6), (20, 50)]``; a malformed part or a size below 1 is a ValueError."""
    out = []
    for part in text.split(","):
        n, m = (int(v) for v in part.split("x"))
        if n < 1 or m < 1:
            raise ValueError(part)
        out.append((n, m))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default="checkpoints/default.pt")
    p.add_argument("--sizes", default="5x6,10x20,20x50", help="N x M groups, comma-separated")
    p.add_argument("--scenarios", type=int, default=10)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args(argv)
    try:
        sizes = parse_sizes(args.sizes)
    except ValueError as e:
        print(f"--sizes: expected N x M groups such as 5x6,20x50, got {args.sizes!r} ({e})", file=sys.stderr)
        return 2
    for name in ("scenarios", "repeats"):
        if getattr(args, name) < 1:
            print(f"--{name}: must be at least 1, got {getattr(args, name)}", file=sys.stderr)
            return 2
    try:
        policy = DualGraphPolicy.from_checkpoint(args.checkpoint)
    except (CheckpointError, OSError) as e:
        print(f"--checkpoint: {e}", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    kernels = {dt: DenseAssign(policy, dt) for dt in ("float32", "float64")}
    cols = ("N x M", "dense float32 (ms)", "dense float64 (ms)", "traced (ms)", "f32 / traced", "f32 / f64")
    print("| " + " | ".join(cols) + " |")
    print("|---|---|---|---|---|---|")
    for n, m in sizes:
        obs = []
        for k in range(args.scenarios):
            sc = scenario_for_seed(10_000_000 + k, n, m, 0.3)
            obs.append(build_observation(obs_static(sc, m, max(n, 2)), Timeline(sc)))

        def traced(o):
            with torch.no_grad():
                return traced_assign_logits(policy, obs_to_batch(o))

        t32 = per_call_ms(kernels["float32"], obs, args.repeats)
        t64 = per_call_ms(kernels["float64"], obs, args.repeats)
        ttr = per_call_ms(traced, obs, args.repeats)
        row = (f"{n} x {m}", f"{t32:.3f}", f"{t64:.3f}", f"{ttr:.3f}", f"{t32 / ttr:.2f}", f"{t32 / t64:.2f}")
        print("| " + " | ".join(row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
