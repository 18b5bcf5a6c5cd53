"""The paper's claims (a)-(d) and the beyond-the-paper figures checked against the merged results, as
Markdown (:func:`report`; the command is ``scripts/claims.py``).

Reads what ``scripts/aggregate.py`` merged (``results/<experiment>/episodes.csv``, ``curves.csv``,
``prediction.csv``); an experiment that has not run is reported as missing. Every number is a mean with its
95 % CI (Student t): over test episodes (scenarios x training seeds) for the test metrics, over training
seeds for the final training reward, and over scenarios for the paired differences (a learned method's
episodes of one scenario are first averaged over its training seeds).

- (a) per cell of ``completion`` (M = 1..6 at C = 0.5, C = 0.05..0.95 at M = 6), for each recipe's policy
  (``Proposed``, ``Proposed (paper recipe)``): its rank among all methods but the oracles and the other
  recipe on makespan (lower is better) and completed tasks (higher is better; ties share the best rank), and
  the paired difference to every other method overall.
- (b) final training reward (mean of the last ``--last`` logged updates of joint RL) per variant of
  ``reward_convergence``, with every seed's value, and the test makespan of the same policies.
- (c) makespan, completed tasks and predictor accuracy per R (``rounds``).
- (d) predictor accuracy (1 - mean relative error over all decision epochs) per encoder and complexity
  (``prediction_accuracy``).
- beyond: paired makespan gap to the oracle (all links, aware split) at M = 6 and over M <= 6, size
  generalisation and decision time.
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dualgraph.evaluation.stats import ci, paired
from dualgraph.experiments.merging import read_rows

PROPOSED = "Proposed"  # the default recipe's policy
PAPER = "Proposed (paper recipe)"  # the paper recipe's policy (and the only one of the ablation sweeps)
RECIPES = (PROPOSED, PAPER)


def fmt(mean: float, half: float, digits: int = 3) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.{digits}g} ± {half:.2g}" if math.isfinite(half) else f"{mean:.{digits}g}"


def load(results: Path, exp: str, name: str) -> list[dict[str, Any]] | None:
    path = results / exp / name
    return read_rows(path) if path.exists() else None


def by_method(rows: Iterable[Mapping[str, Any]], metric: str, *keys: str) -> dict[tuple, list[float]]:
    out: dict[tuple, list[float]] = defaultdict(list)
    for r in rows:
        out[(r["method"], *(r[k] for k in keys))].append(float(r[metric]))
    return out


def is_oracle(label: str) -> bool:
    return label.startswith("Oracle")


def claim_a(results: Path, proposed: str = PROPOSED) -> list[str]:
    """Claim (a) for the learned method ``proposed`` (the default recipe's ``Proposed`` or
    ``Proposed (paper recipe)``), ranked among every method but the oracles and the other recipe's policy."""
    eps = load(results, "completion", "episodes.csv")
    if not eps:
        return ["(a) not measured: `results/completion/episodes.csv` missing."]
    methods = sorted({r["method"] for r in eps})
    if proposed not in methods:
        return [f"(a) not measured: no {proposed} episodes in completion (methods: {methods})."]
    rivals = [m for m in methods if m != proposed and m in RECIPES]
    others = [m for m in methods if m != proposed and not is_oracle(m) and m not in rivals]
    lines = [
        f"**(a) {proposed}: lowest makespan and most completed tasks across M and complexity** "
        "(`completion`)",
        "",
    ]
    lines += [
        f"| cell | {proposed} makespan (s) | rank | best other (s) | {proposed} completed | rank "
        "| best other |"
    ]
    lines += ["|---|---|---|---|---|---|---|"]
    cells = sorted({(r["n_tasks"], r["complexity"]) for r in eps})
    ms, ns = (
        by_method(eps, "makespan", "n_tasks", "complexity"),
        by_method(eps, "n_success", "n_tasks", "complexity"),
    )
    wins_t = wins_n = 0
    for m, c in cells:
        mean_t = {k: statistics.fmean(ms[(k, m, c)]) for k in [proposed, *others] if ms.get((k, m, c))}
        mean_n = {k: statistics.fmean(ns[(k, m, c)]) for k in [proposed, *others] if ns.get((k, m, c))}
        rank_t = 1 + sum(v < mean_t[proposed] - 1e-12 for k, v in mean_t.items() if k != proposed)
        rank_n = 1 + sum(v > mean_n[proposed] + 1e-12 for k, v in mean_n.items() if k != proposed)
        best_t = min((v, k) for k, v in mean_t.items() if k != proposed)
        best_n = max((v, k) for k, v in mean_n.items() if k != proposed)
        wins_t, wins_n = wins_t + (rank_t == 1), wins_n + (rank_n == 1)
        lines.append(
            f"| M = {m}, C = {c} | {fmt(*ci(ms[(proposed, m, c)]))} | {rank_t} "
            f"| {best_t[0]:.3g} ({best_t[1]}) | {fmt(*ci(ns[(proposed, m, c)]))} | {rank_n} "
            f"| {best_n[0]:.3g} ({best_n[1]}) |"
        )
    excluded = "the oracles" + (f" and {', '.join(rivals)}" if rivals else "")
    summary = (
        f"{proposed} is first on makespan in {wins_t} of {len(cells)} cells and first (or tied) on completed "
        f"tasks in {wins_n} of {len(cells)}, among {len(others) + 1} methods ({excluded} excluded)."
    )
    lines += ["", summary]
    lines += [
        "",
        f"Paired differences {proposed} − method over all cells (per scenario; negative makespan = better):",
        "",
    ]
    lines += ["| method | Δ makespan (s) | Δ completed tasks | scenarios |", "|---|---|---|---|"]
    for k in others + rivals + [m for m in methods if is_oracle(m)]:
        dt, ht, n = paired(eps, proposed, k, "makespan")
        dn, hn, _ = paired(eps, proposed, k, "n_success")
        lines.append(f"| {k} | {fmt(dt, ht)} | {fmt(dn, hn)} | {n} |")
    return lines


def final_rewards(curves: list[Mapping[str, Any]], last: int) -> dict[str, dict[int, float]]:
    """Mean reward of the last ``last`` joint-RL updates per (label, training seed)."""
    series: dict[tuple[str, int], list[tuple[int, float]]] = defaultdict(list)
    for r in curves:
        if r["stage"] == "joint_rl" and math.isfinite(float(r["reward"])):
            series[(r["label"], int(r["train_seed"]))].append((int(r["step"]), float(r["reward"])))
    out: dict[str, dict[int, float]] = defaultdict(dict)
    for (label, seed), pts in series.items():
        pts.sort()
        out[label][seed] = statistics.fmean(v for _, v in pts[-last:])
    return out


def claim_b(results: Path, last: int) -> list[str]:
    curves = load(results, "reward_convergence", "curves.csv")
    eps = load(results, "reward_convergence", "episodes.csv") or []
    if not curves:
        return ["(b) not measured: `results/reward_convergence/curves.csv` missing."]
    finals = final_rewards(curves, last)
    ms = by_method(eps, "makespan")
    ns = by_method(eps, "n_success")
    rows = sorted(finals.items(), key=lambda kv: -statistics.fmean(kv[1].values()))
    title = (
        "**(b) reward ordering Proposed > GNN PPO > Mean Split > MLP PPO, No Split lowest** (paper recipe)"
    )
    lines = [f"{title} (`reward_convergence`; final reward = mean of the last {last} joint-RL updates)", ""]
    lines += [
        "| variant | final reward (mean ± CI over seeds) | per seed | test makespan (s) | test completed |"
    ]
    lines += ["|---|---|---|---|---|"]
    for label, seeds in rows:
        per_seed = ", ".join(f"{seeds[s]:.2f}" for s in sorted(seeds))
        lines.append(
            f"| {label} | {fmt(*ci(seeds.values()))} | {per_seed} | {fmt(*ci(ms.get((label,), [])))} "
            f"| {fmt(*ci(ns.get((label,), [])))} |"
        )
    order = [label for label, _ in rows if label in (PAPER, "GNN PPO", "Mean Split", "MLP PPO", "No Split")]
    lines += ["", "Measured order of the paper's five: " + " > ".join(order) + "."]
    return lines


def accuracy(rows: Iterable[Mapping[str, Any]], *keys: str) -> dict[tuple, tuple[float, float]]:
    groups: dict[tuple, list[float]] = defaultdict(list)
    for r in rows:
        if math.isfinite(float(r["rel_error"])):
            groups[tuple(r[k] for k in keys)].append(1.0 - float(r["rel_error"]))
    return {k: ci(v) for k, v in groups.items()}


def claim_c(results: Path) -> list[str]:
    eps = load(results, "rounds", "episodes.csv")
    if not eps:
        return ["(c) not measured: `results/rounds/episodes.csv` missing."]
    preds = load(results, "rounds", "prediction.csv") or []
    acc = accuracy(preds, "method")
    ms, ns = by_method(eps, "makespan"), by_method(eps, "n_success")

    def by_r(s: str) -> tuple[bool, int]:  # the paper recipe's "R = k" first, then "Proposed, R = k"
        return (not s.startswith("R = "), int(s.split("=")[1]) if "=" in s else 99)

    labels = sorted({r["method"] for r in eps}, key=by_r)
    lines = ["**(c) R = 5 message-passing rounds best, R = 6 no better** (`rounds`, M = 6, C ∈ {0.05, 0.35, "
             "0.65, 0.95}; `R = k`: the paper recipe, 3 training seeds; `Proposed, R = k`: the default "
             "recipe)", ""]  # fmt: skip
    lines += ["| R | makespan (s) | completed tasks | predictor accuracy |", "|---|---|---|---|"]
    for label in labels:
        a = acc.get((label,), (math.nan, math.nan))
        lines.append(f"| {label} | {fmt(*ci(ms[(label,)]))} | {fmt(*ci(ns[(label,)]))} | {fmt(*a)} |")
    for ref in ("R = 5", "Proposed, R = 5"):
        if ref not in labels:
            continue
        group = [x for x in labels if x != ref and x.startswith("R = ") == ref.startswith("R = ")]
        if ref == "Proposed, R = 5" and "R = 5" in labels:
            group.append("R = 5")  # the two recipes at R = 5
        for other in group:
            d, h, n = paired(eps, ref, other, "makespan")
            lines.append(f"| {ref} − {other}, paired makespan | {fmt(d, h)} ({n} scenarios) | | |")
    return lines


def claim_d(results: Path) -> list[str]:
    preds = load(results, "prediction_accuracy", "prediction.csv")
    if not preds:
        return ["(d) not measured: `results/prediction_accuracy/prediction.csv` missing."]
    acc = accuracy(preds, "method", "complexity")
    methods = sorted({k[0] for k in acc}, key=lambda s: (s not in RECIPES, s))
    cs = sorted({k[1] for k in acc})
    title = "**(d) Proposed / GNN predictors stable across complexity, MLP worse at both ends**"
    lines = [f"{title} (`prediction_accuracy`; accuracy = 1 − mean relative error over all epochs)", ""]
    lines += ["| C | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for c in cs:
        lines.append(
            f"| {c} | " + " | ".join(fmt(*acc.get((m, c), (math.nan, math.nan))) for m in methods) + " |"
        )
    lines.append("")
    for m in methods:
        vals = [acc[(m, c)][0] for c in cs if (m, c) in acc]
        ends = [acc[(m, c)][0] for c in (cs[0], cs[-1]) if (m, c) in acc]
        mid = [acc[(m, c)][0] for c in cs[1:-1] if (m, c) in acc]
        line = f"- {m}: range over C {min(vals):.3f}..{max(vals):.3f} (spread {max(vals) - min(vals):.3f})"
        if mid:
            line += (
                f"; mean at the two ends {statistics.fmean(ends):.3f} vs {statistics.fmean(mid):.3f} between"
            )
        lines.append(line + ".")
    return lines


def beyond(results: Path) -> list[str]:
    lines = ["**Beyond the paper**", ""]
    comp = load(results, "completion", "episodes.csv") or []
    if any(r["method"] == "Oracle" for r in comp):
        m6 = [r for r in comp if r["n_tasks"] == 6]
        lines += [
            "Paired makespan gap to the oracle (`Oracle`: every assignment under all candidate links and the "
            "aware split) in %, at M = 6 (all complexities) and over every cell (M ≤ 6):",
            "",
        ]
        lines += [
            "| method | gap at M = 6 (%) | gap, all cells (%) | scenarios (M = 6, all) |",
            "|---|---|---|---|",
        ]
        gaps = {
            k: paired(m6, k, "Oracle", "makespan", relative=True, allow_missing=True)
            for k in {r["method"] for r in m6}
        }
        for method, (gap, half, n) in sorted(gaps.items(), key=lambda kv: kv[1][0]):
            if method != "Oracle":
                g_all, h_all, n_all = paired(
                    comp, method, "Oracle", "makespan", relative=True, allow_missing=True
                )
                cols = (method, fmt(100 * gap, 100 * half), fmt(100 * g_all, 100 * h_all), f"{n}, {n_all}")
                lines.append("| " + " | ".join(cols) + " |")
        lines.append("")
    gen = load(results, "generalisation", "episodes.csv")
    if gen:
        cells = sorted({(r["n_uavs"], r["n_tasks"]) for r in gen})
        methods = sorted({r["method"] for r in gen}, key=lambda s: (s not in RECIPES, s))
        ms = by_method(gen, "makespan", "n_uavs", "n_tasks")
        ts = by_method(gen, "decision_time", "n_uavs", "n_tasks")
        lines += ["Size generalisation (trained on N = 5, M ≤ 6; makespan in s):", ""]
        lines += ["| N, M | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
        for n, m in cells:
            vals = [fmt(*ci(ms.get((k, n, m), []))) for k in methods]
            lines.append(f"| {n}, {m} | " + " | ".join(vals) + " |")
        lines += ["", "Decision time per decision (ms, mean over episodes):", ""]
        lines += ["| N, M | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
        for n, m in cells:
            vals = [
                f"{1e3 * statistics.fmean(ts[(k, n, m)]):.3g}" if ts.get((k, n, m)) else "–" for k in methods
            ]
            lines.append(f"| {n}, {m} | " + " | ".join(vals) + " |")
    else:
        lines.append("Generalisation not measured: `results/generalisation/episodes.csv` missing.")
    return lines


def report(results: Path, last: int = 10) -> str:
    """The Markdown of every claim, from the merged results under ``results``; ``last``: joint-RL updates
    averaged for the final training reward."""
    parts = [claim_a(results, PROPOSED), claim_a(results, PAPER), claim_b(results, last), claim_c(results)]
    parts += [claim_d(results), beyond(results)]
    return "\n\n".join("\n".join(p) for p in parts) + "\n"
