"""Train the dual-graph policy in three stages, then evaluate it against the baselines on the test seeds.

    python scripts/train.py                       # default budget (13 min on 2 cores: 765 s measured)
    python scripts/train.py train=quick           # smoke test (24 s on 2 cores, measured)
    python scripts/train.py model=gnn split=mean  # ablations are config choices
    python scripts/train.py resume=outputs/.../checkpoint.pt

It logs (``logging``: the console and Hydra's ``train.log``) the run directory and the evaluation grid at the
start, the stage-3 model selection, and the evaluation table at the end. The final evaluation uses the
``eval`` group (M = ``eval.n_tasks``, C = ``eval.complexity``, N = ``env.n_uavs``); it does not follow an
``env.n_tasks`` / ``env.complexity`` override, and the script says so when they differ. Resuming a run whose
stages are all done trains nothing and says so (the checkpoint's weights are then evaluated).

Scalars go to TensorBoard in the Hydra run directory (``outputs/<date>/<time>``; a ``-m`` sweep's jobs under
``outputs/multirun/<date>/<time>/<job>``, so ``tensorboard --logdir outputs`` sees every run): per stage
``<stage>/charts/*`` and ``<stage>/losses/*`` with CleanRL's names (steps: :mod:`dualgraph.rl.stages`), the
config as text and, with the final evaluation's ``eval/<method>/<metric>`` means, in the HParams view
(``add_hparams``). Checkpoints are ``checkpoint.pt`` (latest) and ``final.pt`` there, and ``save_to=DIR``
also writes ``DIR/<name>.pt`` with its config and evaluation table (existing files there are replaced only
with ``overwrite=true``: ``checkpoints/`` holds the shipped ones).

The whole configuration is checked before any work (:func:`dualgraph.experiments.configs.check_train_script`:
every key of env, train, model, algo, eval and the top level, the training memory, the resume file, a
writable ``save_to``): a bad value exits with code 2 and one line naming the key and the allowed range.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import time

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from dualgraph.experiments.config_groups import refuse_foreign_groups, register_help_resolver

log = logging.getLogger("train")
CONFIGS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "configs")
register_help_resolver(CONFIGS)  # --help lists train.py's own config groups

SAVED = ("{name}.pt", "{name}.yaml", "{name}_evaluation.txt", "{name}_evaluation.csv")


def preflight(cfg: DictConfig) -> None:
    """Check the whole configuration before any work; a bad value exits 2 with one line naming the key."""
    from dualgraph.experiments.configs import check_train_script, fail
    from dualgraph.physics.errors import ValidationError

    try:
        plain = OmegaConf.to_container(cfg, resolve=True)
    except Exception as exc:  # an interpolation that does not resolve
        fail(f"config: {exc}")
    try:
        check_train_script(plain)
    except ValidationError as exc:
        fail(str(exc))
    from dualgraph.nn.policy import resolve_device

    try:
        resolve_device(cfg.get("device", "cpu"))
    except ValueError as exc:  # e.g. cuda without a GPU
        fail(str(exc))
    init = cfg.train.get("init_weights")
    if init:
        from dualgraph.nn.policy import DualGraphPolicy

        try:  # the same architecture as the model group: checked here, not after the labels are loaded
            DualGraphPolicy(instantiate(cfg.model)).load_state_dict(
                DualGraphPolicy.from_checkpoint(init).state_dict()
            )
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            fail(f"train.init_weights: {init}: not a checkpoint of this model ({first})")
    if cfg.resume is not None:
        from dualgraph.rl.checkpoint import load_checkpoint

        if not os.path.isfile(str(cfg.resume)):
            fail(f"resume: {cfg.resume}: no such checkpoint file")
        try:
            load_checkpoint(str(cfg.resume))
        except Exception as exc:  # a checkpoint that does not load: one line, not a traceback
            fail(f"resume: {cfg.resume}: cannot load the checkpoint ({type(exc).__name__}: {exc})")
    if cfg.save_to:
        check_save_to(str(cfg.save_to), cfg.get("save_name", "default"), bool(cfg.get("overwrite", False)))


def check_save_to(folder: str, name: str, overwrite: bool) -> None:
    """``save_to`` must be (or become) a writable folder whose ``<name>.*`` files exist only with
    ``overwrite=true`` -- checked before training, not after it."""
    from dualgraph.experiments.configs import fail

    if os.path.exists(folder) and not os.path.isdir(folder):
        fail(f"save_to: {folder}: not a folder")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        fail(f"save_to: {folder}: cannot create the folder ({exc.strerror or exc})")
    if not os.access(folder, os.W_OK | os.X_OK):
        fail(f"save_to: {folder}: the folder is not writable")
    if not overwrite:
        for pattern in SAVED:
            path = os.path.join(folder, pattern.format(name=name))
            if os.path.exists(path):
                fail(f"save_to: {path} exists; pass overwrite=true to replace it (save_name=... to keep it)")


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


def hparams(cfg: dict) -> dict[str, int | float | str | bool]:
    """The config flattened to ``{"a.b": value}`` with the types TensorBoard's HParams view takes (lists and
    None as text), for ``SummaryWriter.add_hparams``."""
    flat: dict[str, int | float | str | bool] = {}

    def walk(prefix: str, x) -> None:
        if isinstance(x, dict):
            for k, v in x.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        else:
            flat[prefix] = x if isinstance(x, (bool, int, float, str)) else str(x)

    walk("", cfg)
    return flat


def eval_metrics(rows: list[dict]) -> dict[str, float]:
    """The final evaluation as HParams metrics: ``eval/<method>/<metric>`` (means over the grid's test
    episodes) for makespan, completed tasks, objective, episode reward and decision time (s)."""
    keys = ("makespan", "n_success", "objective", "reward", "decision_time")
    return {f"eval/{r['method']}/{k}": float(r[f"{k}_mean"]) for r in rows for k in keys}


def _span(v) -> tuple[float, float]:
    """``(low, high)`` of a config value that is a number or a ``[low, high]`` range."""
    if isinstance(v, (int, float)):
        return float(v), float(v)
    vals = [float(x) for x in v]
    return min(vals), max(vals)


def grid_notes(cfg: DictConfig) -> list[str]:
    """Where the final evaluation grid does not follow the training distribution (``env.n_tasks``,
    ``env.complexity``): one sentence each, empty when the grid lies inside it and reaches its largest M."""
    notes = []
    m_lo, m_hi = _span(cfg.env.n_tasks)
    ms = [int(m) for m in cfg.eval.n_tasks]
    if min(ms) < m_lo or max(ms) > m_hi or max(ms) < m_hi:
        notes.append(
            f"the evaluation grid's M = {ms} (eval.n_tasks) does not follow env.n_tasks = "
            f"{list(cfg.env.n_tasks) if not isinstance(cfg.env.n_tasks, int) else cfg.env.n_tasks}; "
            f"set eval.n_tasks to evaluate on other sizes"
        )
    c_lo, c_hi = _span(cfg.env.complexity)
    cs = [float(c) for c in cfg.eval.complexity]
    if min(cs) < c_lo - 1e-9 or max(cs) > c_hi + 1e-9:
        notes.append(
            f"the evaluation grid's C = {cs} (eval.complexity) lies outside env.complexity = "
            f"{[c_lo, c_hi]}; set eval.complexity to change it"
        )
    return notes


def grid_text(cfg: DictConfig) -> str:
    """The final evaluation grid in one line."""
    n_cells = len(cfg.eval.n_tasks) * len(cfg.eval.complexity)
    return (
        f"evaluation grid: N = {cfg.env.n_uavs}, M = {list(cfg.eval.n_tasks)}, "
        f"C = {list(cfg.eval.complexity)}, "
        f"{cfg.eval.n_seeds} test seeds per cell ({n_cells * cfg.eval.n_seeds} episodes per method); policy "
        f"{cfg.eval.mode} K = {cfg.eval.k} against {list(cfg.eval.baselines)}"
    )


def stages_left(trainer) -> list[str]:
    """The stages ``trainer.run()`` will train (a resumed checkpoint's finished stages are skipped)."""
    from dualgraph.rl.stages import STAGES

    tc = trainer.tc
    todo = [s for s in STAGES if s not in trainer.done_stages]
    return [s for s in todo if s != "imitate" or tc.runs_imitation]


def evaluate_policy(policy, cfg: DictConfig, out_dir: str) -> tuple[str, list[dict]]:
    """Policy vs the configured baselines on the test seeds; writes CSV and returns the printed table and the
    per-method rows of :func:`~dualgraph.evaluation.aggregate`."""
    from dualgraph.baselines import make_method
    from dualgraph.evaluation import aggregate, eval_seeds, evaluate, write_csv
    from dualgraph.nn.method import PolicyMethod

    methods = {"policy": PolicyMethod(policy, mode=cfg.eval.mode, k=cfg.eval.k, seed=cfg.seed)}
    for name in cfg.eval.baselines:
        methods[name] = make_method(name)
    if cfg.get("baseline") is not None:  # +baseline=NAME: configs/baseline/NAME.yaml (keys reach the class)
        extra = instantiate(cfg.baseline)
        methods[extra.name] = extra
    recs = evaluate(
        methods,
        seeds=eval_seeds(cfg.eval.n_seeds),
        n_uavs=cfg.env.n_uavs,
        n_tasks=list(cfg.eval.n_tasks),
        complexity=list(cfg.eval.complexity),
        reconfigure=cfg.env.reconfigure,
    )
    from dualgraph.evaluation.files import atomic_path

    with atomic_path(os.path.join(out_dir, "evaluation.csv")) as tmp:
        write_csv(recs, tmp)
    rows = aggregate(recs, by=("method",))
    lines = [f"{'method':<10}{'makespan (s)':>22}{'completed tasks':>20}{'decision time (ms)':>20}"]
    for r in rows:
        lines.append(
            f"{r['method']:<10}{r['makespan_mean']:>13.2f} ± {r['makespan_ci']:<6.2f}"
            f"{r['n_success_mean']:>11.2f} ± {r['n_success_ci']:<6.2f}{1e3 * r['decision_time_mean']:>16.2f}"
        )
    return "\n".join(lines), rows


@hydra.main(version_base="1.3", config_path="../configs", config_name="config")
def main(cfg: DictConfig) -> None:
    from torch.utils.tensorboard import SummaryWriter

    from dualgraph.rl.stages import Trainer

    refuse_foreign_groups("train")  # e.g. experiment=NAME is benchmark.py's: not a silently switched recipe
    preflight(cfg)
    torch.set_num_threads(cfg.torch_threads)
    out_dir = HydraConfig.get().runtime.output_dir
    log.info("run directory %s (TensorBoard logs, checkpoints, evaluation, train.log)", out_dir)
    log.info(grid_text(cfg))
    for note in grid_notes(cfg):
        log.warning(note)
    plain = OmegaConf.to_container(cfg, resolve=True)
    writer = SummaryWriter(out_dir)
    writer.add_text("hyperparameters", hparam_table(plain))
    env = instantiate(cfg.env, _convert_="all").to_kwargs()
    train_cfg = instantiate(cfg.train, seed=cfg.seed, out_dir=out_dir, env=env)
    train_cfg.final_split, train_cfg.final_topology = cfg.split, cfg.topology
    train_cfg.device = cfg.get("device", "cpu")
    log.info("recipe %s, budget %s, seed %s", cfg.get("recipe_name", "paper"), _budget(), cfg.seed)
    policy_cfg = instantiate(cfg.model)
    ppo_cfg = instantiate(cfg.algo)
    t0 = time.perf_counter()
    trainer = Trainer(
        train_cfg, policy_cfg, ppo_cfg, log=writer.add_scalar, resume=cfg.resume, progress=cfg.progress
    )
    todo = stages_left(trainer)
    if cfg.resume is not None:
        done = ", ".join(trainer.done_stages) or "none"
        if todo:
            log.info("resuming %s: finished stages %s; training %s", cfg.resume, done, ", ".join(todo))
        else:
            log.warning(
                "resuming %s: every stage is finished (%s), so this run trains nothing; it evaluates the "
                "checkpoint's weights (finished stages are not extended by a larger budget)",
                cfg.resume,
                done,
            )
    else:
        log.info("stages: %s", ", ".join(todo))
    policy = trainer.run()
    train_s = time.perf_counter() - t0
    log.info(selection_text(trainer))
    final = trainer.save("final", os.path.join(out_dir, "final.pt"))
    table, rows = evaluate_policy(policy, cfg, out_dir)
    writer.add_text("evaluation", table.replace("\n", "  \n"))
    # HParams view: the whole config against the final evaluation (one row per run, so sweeps compare);
    # run_name="." keeps it in this run's directory
    writer.add_hparams(hparams(plain), eval_metrics(rows), run_name=".", global_step=trainer.step)
    writer.close()
    summary = f"training wall time {train_s:.0f} s (all stages)\n{table}"
    log.info("%s\n%s", grid_text(cfg), summary)
    write_text(os.path.join(out_dir, "evaluation.txt"), summary + "\n")
    if cfg.save_to:
        name = cfg.get("save_name", "default")
        check_save_to(str(cfg.save_to), name, bool(cfg.get("overwrite", False)))  # again: not taken meanwhile
        copy_file(final, os.path.join(cfg.save_to, f"{name}.pt"))
        write_text(os.path.join(cfg.save_to, f"{name}.yaml"), OmegaConf.to_yaml(cfg))
        write_text(os.path.join(cfg.save_to, f"{name}_evaluation.txt"), summary + "\n")
        copy_file(
            os.path.join(out_dir, "evaluation.csv"), os.path.join(cfg.save_to, f"{name}_evaluation.csv")
        )
    write_text(os.path.join(out_dir, "timing.json"), json.dumps({"train_seconds": train_s}))
    log.info(
        "final checkpoint %s%s",
        final,
        f" (copied to {os.path.join(cfg.save_to, cfg.get('save_name', 'default') + '.pt')})"
        if cfg.save_to
        else "",
    )


def write_text(path: str, text: str) -> None:
    from dualgraph.evaluation.files import write_text as atomic_text

    atomic_text(path, text)


def copy_file(src: str, dst: str) -> None:
    """Copy atomically (a unique temporary file in the target folder, fsync, rename)."""
    from dualgraph.evaluation.files import atomic_path

    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)


def _budget() -> str:
    """The chosen ``train`` group option (``default``, ``quick``, ...)."""
    try:
        return str(HydraConfig.get().runtime.choices.get("train", "?"))
    except Exception:  # outside a Hydra run
        return "?"


def selection_text(trainer) -> str:
    """Which weights stage 3 kept (its model selection on validation seeds), in one line."""
    sel = trainer.selection
    if sel is not None:
        return (
            f"stage 3 kept {sel['selected']} (validation reward {sel['validation_reward']:.4f}, best of "
            f"{len(sel['candidates'])} scored); saved as final.pt"
        )
    tc = trainer.tc
    if "joint_rl" not in trainer.done_stages or tc.joint_updates <= 0:
        return "no stage-3 updates: final.pt holds the weights of the last stage that ran"
    if tc.validate_seeds <= 0:
        return "stage 3 had no model selection (validate_seeds = 0): final.pt holds the last update's weights"
    return "stage 3 finished in the resumed checkpoint: final.pt holds the checkpoint's weights"


if __name__ == "__main__":
    sys.exit(main())
