"""Train the dual-graph policy in three stages, then evaluate it against the baselines on the test seeds.

    python scripts/train.py                       # default budget (<= 15 min on 2 cores)
    python scripts/train.py train=quick           # smoke test (< 2 min)
    python scripts/train.py model=gnn split=mean  # ablations are config choices
    python scripts/train.py resume=outputs/.../checkpoint.pt

Logs go to TensorBoard in the Hydra run directory; checkpoints are ``checkpoint.pt`` (latest) and
``final.pt`` there, and ``save_to=DIR`` also writes ``DIR/<name>.pt`` with its config and evaluation table.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf


def hparam_table(cfg: dict) -> str:
    """Hyperparameters as a Markdown table (logged as TensorBoard text)."""
    flat = []

    def walk(prefix: str, x) -> None:
        if isinstance(x, dict):
            for k, v in x.items():
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            flat.append((prefix, x))

    walk("", cfg)
    return "|param|value|\n|-|-|\n" + "\n".join(f"|{k}|{v}|" for k, v in flat)


def evaluate_policy(policy, cfg: DictConfig, out_dir: str) -> str:
    """Policy vs the configured baselines on the test seeds; writes CSV and returns the printed table."""
    from dualgraph.baselines import make_method
    from dualgraph.evaluation import aggregate, eval_seeds, evaluate, write_csv
    from dualgraph.nn.method import PolicyMethod

    methods = {"policy": PolicyMethod(policy, mode=cfg.eval.mode, k=cfg.eval.k, seed=cfg.seed)}
    for name in cfg.eval.baselines:
        methods[name] = make_method(name)
    recs = evaluate(
        methods,
        seeds=eval_seeds(cfg.eval.n_seeds),
        n_uavs=cfg.env.n_uavs,
        n_tasks=list(cfg.eval.n_tasks),
        complexity=list(cfg.eval.complexity),
        reconfigure=cfg.env.reconfigure,
    )
    write_csv(recs, os.path.join(out_dir, "evaluation.csv"))
    rows = aggregate(recs, by=("method",))
    lines = [f"{'method':<10}{'makespan (s)':>22}{'completed tasks':>20}{'decision time (ms)':>20}"]
    for r in rows:
        lines.append(
            f"{r['method']:<10}{r['makespan_mean']:>13.2f} ± {r['makespan_ci']:<6.2f}"
            f"{r['n_success_mean']:>11.2f} ± {r['n_success_ci']:<6.2f}{1e3 * r['decision_time_mean']:>16.2f}"
        )
    return "\n".join(lines)


@hydra.main(version_base="1.3", config_path="../configs", config_name="config")
def main(cfg: DictConfig) -> None:
    from torch.utils.tensorboard import SummaryWriter

    from dualgraph.rl.stages import Trainer

    torch.set_num_threads(cfg.torch_threads)
    out_dir = HydraConfig.get().runtime.output_dir
    plain = OmegaConf.to_container(cfg, resolve=True)
    writer = SummaryWriter(out_dir)
    writer.add_text("hyperparameters", hparam_table(plain))
    env = instantiate(cfg.env, _convert_="all").to_kwargs()
    train_cfg = instantiate(cfg.train, seed=cfg.seed, out_dir=out_dir, env=env)
    train_cfg.final_split, train_cfg.final_topology = cfg.split, cfg.topology
    train_cfg.device = cfg.get("device", "cpu")
    print(f"recipe {cfg.get('recipe_name', 'paper')}; run directory {out_dir}", flush=True)
    policy_cfg = instantiate(cfg.model)
    ppo_cfg = instantiate(cfg.algo)
    t0 = time.perf_counter()
    trainer = Trainer(
        train_cfg, policy_cfg, ppo_cfg, log=writer.add_scalar, resume=cfg.resume, progress=cfg.progress
    )
    policy = trainer.run()
    train_s = time.perf_counter() - t0
    final = trainer.save("final", os.path.join(out_dir, "final.pt"))
    table = evaluate_policy(policy, cfg, out_dir)
    writer.add_text("evaluation", table.replace("\n", "  \n"))
    writer.close()
    summary = f"training wall time {train_s:.0f} s (all stages)\n{table}"
    print(summary)
    with open(os.path.join(out_dir, "evaluation.txt"), "w") as fh:
        fh.write(summary + "\n")
    if cfg.save_to:
        os.makedirs(cfg.save_to, exist_ok=True)
        name = cfg.get("save_name", "default")
        shutil.copy(final, os.path.join(cfg.save_to, f"{name}.pt"))
        with open(os.path.join(cfg.save_to, f"{name}.yaml"), "w") as fh:
            fh.write(OmegaConf.to_yaml(cfg))
        with open(os.path.join(cfg.save_to, f"{name}_evaluation.txt"), "w") as fh:
            fh.write(summary + "\n")
        shutil.copy(
            os.path.join(out_dir, "evaluation.csv"), os.path.join(cfg.save_to, f"{name}_evaluation.csv")
        )
    json.dump({"train_seconds": train_s}, open(os.path.join(out_dir, "timing.json"), "w"))


if __name__ == "__main__":
    sys.exit(main())
