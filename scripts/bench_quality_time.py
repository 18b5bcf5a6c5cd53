"""Quality vs decision time of the allocators, one decision at t = 0, paired on held-out scenarios.

For each size group, scenarios of our generator from fixed seeds (default the test seeds ``10_000_000 + k``,
complexity ``--complexity``); each method decides once at t = 0 and its decision is simulated to the end,
held fixed (rates from ``allocate``, :func:`dualgraph.physics.timeline.simulate`). Methods run
**interleaved in one process** (per scenario, every method in turn, the order rotated per scenario; a fresh
:class:`~dualgraph.physics.scenario.Scenario` object per call, so no method reuses another's per-scenario
caches) so that the load of a shared machine affects all of them alike. Decision time: wall seconds of one
``decide`` and the process's CPU seconds over it (on a loaded machine the wall time is mostly waiting for a
core; the CPU time is the work), warm: numba kernels compiled and the policy's trace built on a warm-up
scenario first; Python's cyclic garbage collector is paused during each call and runs between calls, so a
collection that earlier allocations trigger is not charged to whichever method happens to run then.

Gap: ``(makespan - reference makespan) / reference makespan`` where the reference is, at 5 x 1..6, the
strong oracle (every assignment under every candidate link and the aware split) and, at the larger sizes,
the **best known solution**: the best decision (objective, then makespan) of every method run on the
scenario and of a long learned search (``--long``: starts 16, descents 4, no budget). Paired differences
with 95 % CI (:func:`dualgraph.evaluation.stats.ci`).

    python scripts/bench_quality_time.py --groups 5x1-6:60,10x20:12,20x50:30,50x100:3 \
        --out results/quality_time

Writes ``episodes.csv`` (one row per scenario and method), ``summary.csv`` and ``table.md`` to ``--out``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import gc  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402

from dualgraph.baselines import make_method  # noqa: E402
from dualgraph.baselines.oracle import STRONG_RULE, LocalSearch, Oracle  # noqa: E402
from dualgraph.evaluation.seeds import scenario_for_seed  # noqa: E402
from dualgraph.evaluation.stats import ci  # noqa: E402
from dualgraph.nn.checkpoint import CheckpointError  # noqa: E402
from dualgraph.nn.method import PolicyMethod  # noqa: E402
from dualgraph.nn.policy import DualGraphPolicy  # noqa: E402
from dualgraph.nn.search import learned_search  # noqa: E402
from dualgraph.physics.objective import objective  # noqa: E402
from dualgraph.physics.timeline import simulate  # noqa: E402

# evaluation budgets per size group (simulations): local_search and the learned search at each
BUDGETS = {
    "5x1-6": (10, 25, 50, 100, 150),
    "10x20": (100, 250, 500, 1000),
    "20x50": (250, 500, 1000, 1500, 2000, 3000),
    "50x100": (1000, 3000, 10000),
}
LONG = {"starts": 16, "descents": 4}  # the best-known search (no budget)


def parse_groups(text: str) -> list[tuple[str, int, tuple[int, ...], int]]:
    """``"5x1-6:60,20x50:6"`` → ``[(label, N, Ms, count)]`` (M cycles through its range); a group without
    budgets in :data:`BUDGETS`, a count below 1 or a malformed part is a ValueError."""
    out = []
    for part in text.split(","):
        size, count = part.split(":")
        n, ms = size.split("x")
        lo, _, hi = ms.partition("-")
        if size not in BUDGETS or int(count) < 1:
            raise ValueError(part)
        out.append((size, int(n), tuple(range(int(lo), int(hi or lo) + 1)), int(count)))
    return out


class Learned:
    """The learned search as a method (``nn.search.learned_search``) with a fixed configuration."""

    def __init__(self, policy, **kw):
        self.policy, self.kw, self.last = policy, kw, None

    def decide(self, scenario, timeline=None):
        self.last = learned_search(self.policy, scenario, timeline, **self.kw)
        return self.last.decision


def methods(group: str, policy, prior: str = "dense", sizes=None) -> list[tuple[str, str, object]]:
    """``(name, budget label, method)`` of one size group; ``prior``: how the learned search computes the
    policy's logits (``dense``: the compiled kernel, ``traced``: the traced torch forward; the same logits
    to float32 rounding), and ``learned_traced`` is the default search on the traced forward. ``sizes``: a
    second policy (the one trained across sizes) whose K = 1 decision and learned search (default and every
    budget) are added as ``policy_k1_sizes`` / ``learned_sizes``."""
    fast = {"dense": True} if prior == "dense" else {"traced": True}
    out: list[tuple[str, str, object]] = [
        ("greedy", "", make_method("greedy")),
        ("heft", "", make_method("heft")),
        ("heft_all", "", make_method("heft_all")),
        ("local_search", "default", LocalSearch()),
        ("policy_k1", "", PolicyMethod(policy)),
        ("policy_k16_sim", "", PolicyMethod(policy, k=16, selector="simulator")),
        ("policy_search_local", "default", PolicyMethod(policy, plan="search_local")),
        ("learned", "default", Learned(policy, own=False, **fast)),
        ("learned_traced", "default", Learned(policy, own=False, traced=True)),
        ("policy_search", "default", PolicyMethod(policy, plan="search")),
    ]
    if sizes is not None:
        out.append(("policy_k1_sizes", "", PolicyMethod(sizes)))
        out.append(("learned_sizes", "default", Learned(sizes, own=False, **fast)))
    for b in BUDGETS[group]:
        out.append(("local_search", str(b), LocalSearch(max_evals=b)))
        out.append(("learned", str(b), Learned(policy, max_evals=b, own=False, **fast)))
        if sizes is not None:
            out.append(("learned_sizes", str(b), Learned(sizes, max_evals=b, own=False, **fast)))
    b = BUDGETS[group][-1]
    # ablations at the largest budget: the moves in a random order; one move per batch (no combining)
    out.append(
        ("learned_random_order", str(b), Learned(policy, max_evals=b, own=False, order="random", **fast))
    )
    out.append(
        ("learned_single_move", str(b), Learned(policy, max_evals=b, own=False, combine=False, **fast))
    )
    return out


def score(sc, dec) -> tuple[float, float, int]:
    out = simulate(sc, dec)
    return objective(out), out.makespan, out.n_success


def run_group(group, n, ms, count, seed0, complexity, policy, rows, long_search, prior="dense", sizes=None):
    meths = methods(group, policy, prior, sizes)
    warm = scenario_for_seed(seed0 - 1, n, ms[-1], complexity)  # not one of the measured scenarios
    for _, _, m in meths:
        m.decide(warm)
        m.decide(scenario_for_seed(seed0 - 1, n, ms[-1], complexity))
        for mm in ms[:-1]:  # every M once: a kernel may compile a specialisation for a size (e.g. M = 1)
            m.decide(scenario_for_seed(seed0 - 1, n, mm, complexity))
    for k in range(count):
        seed, m_tasks = seed0 + k, ms[k % len(ms)]
        res = []
        rot = k % len(meths)
        for name, budget, meth in meths[rot:] + meths[:rot]:
            sc = scenario_for_seed(seed, n, m_tasks, complexity)
            if hasattr(meth, "reset"):
                meth.reset(seed)
            gc.disable()  # the collector runs between calls, not inside one (module docstring)
            try:
                t0, c0 = time.perf_counter(), time.process_time()
                dec = meth.decide(sc)
                dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            finally:
                gc.enable()
            obj, span, succ = score(sc, dec)
            evals = meth.last.evals if isinstance(meth, Learned) else ""
            res.append(dict(method=name, budget=budget, objective=obj, makespan=span, n_success=succ,
                            decision_time=dt, cpu_time=cpu, evals=evals))  # fmt: skip
        sc = scenario_for_seed(seed, n, m_tasks, complexity)
        t0, c0 = time.perf_counter(), time.process_time()
        if group.startswith("5x"):
            ref_dec, ref_name = Oracle(STRONG_RULE).decide(sc), "oracle"
        else:
            long_policy, ref_name = (
                (sizes, "long_learned_sizes") if sizes is not None else (policy, "long_learned")
            )
            ref_dec = learned_search(long_policy, sc, **LONG, own=False).decision
        ref_time, ref_cpu = time.perf_counter() - t0, time.process_time() - c0
        obj, span, succ = score(sc, ref_dec)
        res.append(dict(method=ref_name, budget="", objective=obj, makespan=span, n_success=succ,
                        decision_time=ref_time, cpu_time=ref_cpu, evals=""))  # fmt: skip
        if group.startswith("5x"):
            ref = res[-1]
        else:  # best known: the best decision of any run on this scenario
            ref = min(res, key=lambda r: (-r["objective"], r["makespan"]))
        for r in res:
            r.update(group=group, seed=seed, n_uavs=n, n_tasks=m_tasks, complexity=complexity,
                     ref_makespan=ref["makespan"], ref_objective=ref["objective"], ref_method=ref["method"],
                     gap=(r["makespan"] - ref["makespan"]) / ref["makespan"])  # fmt: skip
            rows.append(r)
        print(f"{group} seed {seed} M={m_tasks}: ref {ref['method']} {ref['makespan']:.2f}", file=sys.stderr)


def summarise(rows):
    by = defaultdict(dict)
    for r in rows:
        by[(r["group"], r["method"], r["budget"])][r["seed"]] = r
    out = []
    for (group, method, budget), per in by.items():
        ls = by.get((group, "local_search", "default"), {})
        common = sorted(set(per) & set(ls))
        gap = ci([100 * r["gap"] for r in per.values()])
        d_span = ci([per[s]["makespan"] - ls[s]["makespan"] for s in common])
        d_rel = ci([100 * (per[s]["makespan"] - ls[s]["makespan"]) / ls[s]["makespan"] for s in common])
        ev = [float(r["evals"]) for r in per.values() if r["evals"] != ""]
        out.append(dict(
            group=group, method=method, budget=budget, n=len(per),
            gap_pct=gap[0], gap_ci=gap[1],
            time_ms=1e3 * statistics.fmean(r["decision_time"] for r in per.values()),
            time_median_ms=1e3 * statistics.median(r["decision_time"] for r in per.values()),
            cpu_ms=1e3 * statistics.fmean(r["cpu_time"] for r in per.values()),
            n_success=statistics.fmean(r["n_success"] for r in per.values()),
            vs_ls_makespan_s=d_span[0], vs_ls_makespan_ci=d_span[1],
            vs_ls_pct=d_rel[0], vs_ls_pct_ci=d_rel[1],
            evals=statistics.fmean(ev) if ev else math.nan,
        ))  # fmt: skip
    return out


def table(summary) -> str:
    lines = [
        "| group | method | budget (sims) | n | gap % (95 % CI) | mean wall ms | mean CPU ms "
        "| vs local_search: makespan s (CI) | vs local_search % (CI) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['group']} | {s['method']} | {s['budget'] or '-'} | {s['n']} | {s['gap_pct']:+.2f} ± "
            f"{s['gap_ci']:.2f} | {s['time_ms']:.1f} | {s['cpu_ms']:.1f} | {s['vs_ls_makespan_s']:+.3f} ± "
            f"{s['vs_ls_makespan_ci']:.3f} | {s['vs_ls_pct']:+.2f} ± {s['vs_ls_pct_ci']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def plot(summary_csv: Path, figures: Path) -> list[Path]:
    """``figures/quality_time.png`` / ``.pdf`` from a summary (:func:`dualgraph.experiments.plotting.
    fig_quality_time`, also ``make figures`` and ``notebooks/quality_time.ipynb``)."""
    from dualgraph.experiments.plotting import fig_quality_time, save

    fig = fig_quality_time(summary_csv.parent)
    assert fig is not None, summary_csv  # main checks that the summary exists
    return save(fig, figures, "quality_time")


def targets(rows) -> str:
    """The paired comparisons behind the issue's targets, from ``episodes.csv``'s rows: every learned search
    (and budget) minus ``local_search`` (default) in makespan s and % with the CPU-time ratio, each K = 1
    policy minus ``heft_all`` in %, and the ablations minus the learned search at the same budget."""
    by = defaultdict(dict)
    for r in rows:
        by[(r["group"], r["method"], r["budget"])][r["seed"]] = r
    groups = list(dict.fromkeys(r["group"] for r in rows))
    out = []

    def paired(a, b):
        common = sorted(set(a) & set(b))
        ds = ci([float(a[s]["makespan"]) - float(b[s]["makespan"]) for s in common])
        dp = ci([100 * (float(a[s]["makespan"]) / float(b[s]["makespan"]) - 1) for s in common])
        cpu = [statistics.fmean(float(x[s]["cpu_time"]) for s in common) * 1e3 for x in (a, b)]
        return ds, dp, cpu, len(common)

    for g in groups:
        ls = by.get((g, "local_search", "default"), {})
        for (gg, method, budget), per in by.items():
            if gg != g or not method.startswith("learned") or "_order" in method or "_move" in method:
                continue
            ds, dp, cpu, n = paired(per, ls)
            out.append(
                f"{g} {method} {budget} - LS s: {ds[0]:+.3f} ± {ds[1]:.3f} (n={n}) "
                f"%: {dp[0]:+.3f} ± {dp[1]:.3f} cpu {cpu[0]:.1f} vs {cpu[1]:.1f} ms ({cpu[0] / cpu[1]:.2f}x)"
            )
        ha = by.get((g, "heft_all", ""), {})
        for k1 in ("policy_k1", "policy_k1_sizes"):
            if (g, k1, "") in by:
                _, dp, _, n = paired(by[(g, k1, "")], ha)
                out.append(f"{k1} - heft_all {g} %: {dp[0]:+.3f} ± {dp[1]:.3f} (n={n})")
        for abl in ("learned_random_order", "learned_single_move"):
            for (gg, method, budget), per in by.items():
                if gg == g and method == abl:
                    ds, _, _, n = paired(per, by.get((g, "learned", budget), {}))
                    out.append(f"{g} {abl} {budget} - learned s: {ds[0]:+.3f} ± {ds[1]:.3f} (n={n})")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", default="5x1-6:60,10x20:12,20x50:30,50x100:3")
    ap.add_argument("--seed0", type=int, default=10_000_000, help="first seed (default: the test seeds)")
    ap.add_argument("--complexity", type=float, default=0.3)
    ap.add_argument("--checkpoint", default="checkpoints/default.pt")
    ap.add_argument(
        "--sizes-checkpoint", default="checkpoints/sizes.pt",
        help="a second policy (trained across sizes) for the *_sizes rows; '' leaves them out",
    )  # fmt: skip
    ap.add_argument("--out", default="results/quality_time")
    ap.add_argument("--plot", action="store_true", help="only draw figures/quality_time from --out's summary")
    ap.add_argument(
        "--targets", action="store_true", help="only print (and write targets.txt) the paired comparisons"
    )  # fmt: skip
    ap.add_argument("--figures", default="figures")
    ap.add_argument(
        "--prior", choices=("dense", "traced"), default="dense",
        help="the learned search's forward: the compiled dense kernel (default) or the traced torch one",
    )  # fmt: skip
    args = ap.parse_args(argv)
    need = "summary.csv" if args.plot else "episodes.csv" if args.targets else None
    if need and not (Path(args.out) / need).is_file():
        print(f"error: --out: no {need} in {args.out} (run the benchmark first)", file=sys.stderr)
        return 2
    if args.plot:
        print(plot(Path(args.out) / "summary.csv", Path(args.figures)))
        return 0
    if args.targets:
        with open(Path(args.out) / "episodes.csv", newline="") as fh:
            text = targets(list(csv.DictReader(fh)))
        (Path(args.out) / "targets.txt").write_text(text)
        print(text, end="")
        return 0
    try:
        groups = parse_groups(args.groups)
    except ValueError:
        print(
            f"error: --groups: expected GROUP:COUNT,... with GROUP in {', '.join(BUDGETS)}, "
            f"got {args.groups!r}",
            file=sys.stderr,
        )
        return 2
    torch.set_num_threads(1)
    try:
        policy = DualGraphPolicy.from_checkpoint(args.checkpoint)
        sizes = DualGraphPolicy.from_checkpoint(args.sizes_checkpoint) if args.sizes_checkpoint else None
    except CheckpointError as e:
        print(f"error: checkpoint: {e}", file=sys.stderr)
        return 2
    rows: list[dict] = []
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for group, n, ms, count in groups:
        run_group(group, n, ms, count, args.seed0, args.complexity, policy, rows, LONG, args.prior, sizes)
        with open(out / "episodes.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        summary = summarise(rows)
        with open(out / "summary.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(summary[0]))
            w.writeheader()
            w.writerows(summary)
        (out / "table.md").write_text(table(summary))
    print(table(summarise(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
