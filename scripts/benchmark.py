"""Run the paper's experiments (Sec. IV-A) as Hydra jobs: one job = one (experiment variant, training seed).

    python scripts/benchmark.py -m experiment=reward_convergence hydra/launcher=joblib   # the whole sweep
    python scripts/benchmark.py -m experiment=completion variant=greedy,proposed seed=0  # part of it
    python scripts/benchmark.py experiment=completion variant=proposed seed=1 force=true # one job, again
    python scripts/benchmark.py aggregate=true experiment=completion                     # merge the jobs

A job trains its policy if it needs one that is not in ``outputs/models/`` yet (else loads it), evaluates
on the fixed test seeds and writes ``results/<experiment>/<variant>-s<seed>/`` (CSV + ``metadata.json``). A
finished job is skipped unless ``force=true``. Experiments: ``configs/experiment/*.yaml``; the logic lives
in :mod:`dualgraph.experiments` and this file is the Hydra glue.

The job's whole configuration (the variant's with its recipe and overrides) is checked before any work
(:func:`dualgraph.experiments.configs.check_benchmark_script`): a bad value exits with code 2 and one line
naming the key. Every output file is written atomically (a unique temporary file in its folder, fsync,
rename), so two sweeps into one results directory never clash on a file.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate, to_absolute_path
from omegaconf import DictConfig, OmegaConf

from dualgraph.experiments.config_groups import refuse_foreign_groups, register_help_resolver
from dualgraph.experiments.configs import fail


def quiet_schema_warning() -> None:
    """configs/hydra/launcher/*.yaml override the launcher plugins' configs of the same name on purpose; Hydra
    warns about it when composing (in the launching process and, once, in each worker)."""
    warnings.filterwarnings("ignore", message="(?s).*validated against ConfigStore schema with the same name")


quiet_schema_warning()


def plain(node) -> dict:
    return OmegaConf.to_container(node, resolve=True)


CONFIGS = Path(__file__).resolve().parents[1] / "configs"
register_help_resolver(CONFIGS)  # --help lists benchmark.py's own config groups


def recipe_changes(name: str, budget: str) -> DictConfig:
    """A variant's recipe: ``configs/recipe/<name>.yaml``'s model / algo changes and its train settings over
    the budget ``configs/train/<budget>.yaml`` -- the same merge as ``scripts/train.py recipe=<name>
    train=<budget>`` composes."""
    path, budget_path = CONFIGS / "recipe" / f"{name}.yaml", CONFIGS / "train" / f"{budget}.yaml"
    for p in (path, budget_path):
        if not p.is_file():
            fail(f"variants: recipe {name!r} with budget {budget!r} needs {p.relative_to(CONFIGS.parent)}")
    r = OmegaConf.load(path)
    if "defaults" in r:
        fail(f"variants: recipe {name!r} has a defaults list; use it as the experiment's recipe")
    train = OmegaConf.merge(OmegaConf.load(budget_path), r.get("train", {}))
    return OmegaConf.create(
        {"model": r.get("model", {}), "algo": r.get("algo", {}), "train": train, "recipe_name": name}
    )


def command_line_settings(groups: tuple[str, ...]) -> DictConfig:
    """The job's command-line settings of keys under ``groups`` (e.g. ``algo.n_envs=4``; group choices such
    as ``train=quick`` are not keys and are left out), to apply again over a variant's recipe."""
    dotlist = []
    for o in HydraConfig.get().overrides.task if HydraConfig.initialized() else []:
        key = o.split("=", 1)[0].lstrip("+~")
        if "=" in o and key.split(".", 1)[0] in groups and "." in key and not o.startswith("~"):
            dotlist.append(f"{key}={o.split('=', 1)[1]}")
    return OmegaConf.from_dotlist(dotlist)


def variant_config(cfg: DictConfig, variant) -> DictConfig:
    """The job config of ``variant``: with its recipe (if other than the experiment's; its budget from
    ``bench.recipe_train``; command-line settings of model / algo / train keys still apply over it) or,
    under the experiment's recipe and its own budget (``train=paper`` for the paper recipe that the sweeps
    use, ``train=default``), ``bench.train``; then the variant's overrides."""
    if variant.recipe is not None and variant.recipe != cfg.get("recipe_name"):
        budgets = plain(cfg.bench.get("recipe_train", {}))
        rc = recipe_changes(variant.recipe, budgets.get(variant.recipe, "default"))
        vcfg = OmegaConf.create(OmegaConf.to_container(cfg))  # not in struct mode: a recipe may add keys
        vcfg = OmegaConf.merge(vcfg, {"model": rc.model, "algo": rc.algo, "recipe_name": rc.recipe_name})
        vcfg.train = rc.train
        return OmegaConf.merge(
            vcfg, command_line_settings(("model", "algo", "train")), dict(variant.overrides)
        )
    vcfg = OmegaConf.merge(cfg, dict(variant.overrides))
    if HydraConfig.get().runtime.choices.get("train") in ("default", "paper"):
        vcfg.train = OmegaConf.merge(vcfg.train, cfg.bench.train)
    return vcfg


def load_policy(vcfg: DictConfig, seed: int, models_dir: Path):
    """Train or load the variant's policy from the model store; returns ``(policy, info)``."""
    from dualgraph.experiments import model_key, train_or_load

    env = instantiate(vcfg.env, _convert_="all").to_kwargs()
    spec = {
        "train": {k: v for k, v in plain(vcfg.train).items() if k not in ("_target_", "out_dir")},
        "model": {k: v for k, v in plain(vcfg.model).items() if k != "_target_"},
        "algo": {k: v for k, v in plain(vcfg.algo).items() if k != "_target_"},
        "env": env,
        "split": vcfg.split,
        "topology": vcfg.topology,
        "seed": int(seed),
    }
    key = model_key(spec)
    train_cfg = instantiate(vcfg.train, seed=int(seed), out_dir=str(models_dir / key), env=env)
    train_cfg.final_split, train_cfg.final_topology = vcfg.split, vcfg.topology
    policy, info = train_or_load(
        models_dir / key, train_cfg, instantiate(vcfg.model), instantiate(vcfg.algo), spec, vcfg.progress
    )
    return policy, {**info, "model_key": key}


def policy_kwargs(cfg: DictConfig, variant) -> dict:
    """The learned variant's PolicyMethod arguments: the experiment's ``bench.mode`` / ``k`` / ``selector``,
    then the variant's ``policy`` over them."""
    b = cfg.bench
    return {"mode": b.mode, "k": b.k, "selector": b.selector, **dict(variant.policy)}


def load_checkpoint(path: str):
    """A committed policy checkpoint (``Variant.checkpoint``, relative to the repository root): ``(policy,
    info)`` with the file's path and SHA-256 in ``info``."""
    import hashlib

    from dualgraph.nn.policy import DualGraphPolicy

    full = Path(to_absolute_path(path))
    policy = DualGraphPolicy.from_checkpoint(full)
    return policy, {"checkpoint": path, "checkpoint_sha256": hashlib.sha256(full.read_bytes()).hexdigest()}


def run_task_graphs(cfg: DictConfig, out: Path) -> dict:
    from dualgraph.experiments.task_graphs import write_task_graphs

    tg = cfg.bench.task_graphs
    write_task_graphs(
        out, tg.complexity, tg.n_tasks, tg.stats_complexity, tg.stats_n_tasks, tg.n_draws, cfg.seed
    )
    return {}


def run_evaluation(cfg: DictConfig, variant, out: Path, models_dir: Path) -> dict:
    """Train/load, evaluate on every grid, optionally measure the predictor; returns timing info."""
    from dualgraph.baselines import make_method
    from dualgraph.evaluation import eval_seeds, evaluate, write_csv
    from dualgraph.evaluation.files import atomic_path, write_text
    from dualgraph.experiments import prediction_rows

    b = cfg.bench
    vcfg = variant_config(cfg, variant)
    reconfigure = cfg.env.reconfigure if b.reconfigure is None else b.reconfigure
    if variant.reconfigure is not None:
        reconfigure = variant.reconfigure
    info: dict = {"reconfigure": bool(reconfigure)}
    methods, policy = {}, None
    if variant.learned:
        from dualgraph.nn.method import PolicyMethod

        t0 = time.perf_counter()
        if variant.checkpoint is not None:
            policy, tinfo = load_checkpoint(variant.checkpoint)
        else:
            policy, tinfo = load_policy(vcfg, cfg.seed, models_dir)
            curve = Path(tinfo["model_dir"]) / "curve.csv"
            if curve.exists():
                write_text(out / "curve.csv", curve.read_text(encoding="utf-8"))
        info.update(tinfo, load_seconds=time.perf_counter() - t0)
        kw = policy_kwargs(cfg, variant)
        info["policy_method"] = kw
        methods[variant.label] = PolicyMethod(policy, seed=cfg.seed, name=variant.label, **kw)
    for name in variant.methods:
        methods[variant.label_of(name)] = make_method(name)
    seeds = variant.test_seeds(eval_seeds(b.n_eval_seeds), cfg.seed)
    info["eval_seeds"] = seeds
    records, preds = [], []
    t0 = time.perf_counter()
    for grid in b.grids:
        n_tasks = [m for m in grid.n_tasks if variant.max_tasks is None or m <= variant.max_tasks]
        if not n_tasks:
            continue
        records += evaluate(
            methods,
            seeds=seeds,
            n_uavs=list(grid.n_uavs),
            n_tasks=n_tasks,
            complexity=list(grid.complexity),
            reconfigure=bool(reconfigure),
            allocator=cfg.env.allocator,
            omega=(cfg.env.omega1, cfg.env.omega2, cfg.env.omega3),
        )
    info["eval_seconds"] = time.perf_counter() - t0
    with atomic_path(out / "episodes.csv") as tmp:
        write_csv(records, tmp)
    if b.prediction and policy is not None:
        t0 = time.perf_counter()
        for grid in b.grids:
            preds += prediction_rows(
                policy, variant.label, seeds, list(grid.n_uavs), list(grid.n_tasks), list(grid.complexity),
                reconfigure=bool(reconfigure), mode=b.mode, k=b.k, torch_seed=cfg.seed,
                allocator=cfg.env.allocator,
            )  # fmt: skip
        with atomic_path(out / "prediction.csv") as tmp:
            write_csv(preds, tmp)
        info["prediction_seconds"] = time.perf_counter() - t0
    info["n_episodes"] = len(records)
    return info


def preflight(cfg: DictConfig, variant) -> None:
    """Check the job's whole configuration (the variant's, as it will train) before any work."""
    from dualgraph.baselines import METHOD_NAMES
    from dualgraph.experiments.configs import check_benchmark_script
    from dualgraph.physics.errors import ValidationError

    try:
        check_benchmark_script(plain(cfg), learned=False)
        if variant.learned and variant.checkpoint is None:
            check_benchmark_script(plain(variant_config(cfg, variant)), learned=True)
    except ValidationError as exc:
        fail(str(exc))
    except SystemExit:
        raise
    except Exception as exc:  # an interpolation or merge that does not resolve
        fail(f"config: {type(exc).__name__}: {exc}")
    for name in variant.methods:
        if name not in METHOD_NAMES:
            fail(f"variants.{variant.name}.methods: {name!r} is not a method ({', '.join(METHOD_NAMES)})")
    if variant.learned:
        from dualgraph.nn.checkpoint import CheckpointError
        from dualgraph.nn.method import PolicyMethod
        from dualgraph.nn.policy import DualGraphPolicy

        try:  # the checkpoint loads; the PolicyMethod arguments (checked on any policy when it trains)
            policy = load_checkpoint(variant.checkpoint)[0] if variant.checkpoint else DualGraphPolicy()
        except (CheckpointError, OSError) as exc:
            fail(f"variants.{variant.name}.checkpoint: {exc}")
        try:
            PolicyMethod(policy, **policy_kwargs(cfg, variant))
        except (TypeError, ValueError) as exc:
            fail(f"variants.{variant.name}.policy: {exc}")


@hydra.main(version_base="1.3", config_path="../configs", config_name="config")
def main(cfg: DictConfig) -> None:
    from dualgraph.experiments import (
        Variant,
        clear_job,
        is_finished,
        job_name,
        write_metadata,
    )
    from dualgraph.experiments.merging import merge_experiment

    quiet_schema_warning()
    refuse_foreign_groups("benchmark")  # e.g. +baseline=NAME is train.py's
    if "bench" not in cfg or OmegaConf.is_missing(cfg.bench, "name"):
        names = sorted(p.stem for p in (Path(__file__).parents[1] / "configs" / "experiment").glob("*.yaml"))
        fail(f"choose an experiment: experiment=<{'|'.join(n for n in names if n != 'base')}>")
    results = Path(to_absolute_path(cfg.results_dir))
    exp_dir = results / cfg.bench.name
    if cfg.aggregate:
        for name, path in merge_experiment(exp_dir).items():
            print(f"wrote {name}: {path}")
        return
    if cfg.variant not in cfg.variants:
        fail(f"variant: {cfg.variant!r} is not in experiment {cfg.bench.name} ({list(cfg.variants)})")
    variant = Variant.from_dict(cfg.variant, plain(cfg.variants[cfg.variant]))
    preflight(cfg, variant)
    job = job_name(variant.name, cfg.seed)
    if not variant.runs_for(cfg.seed):
        print(
            f"{cfg.bench.name}/{job}: not run (variant {variant.name} runs for seeds {list(variant.seeds)})"
        )
        return
    out = exp_dir / job
    if is_finished(out) and not cfg.force:
        print(f"{cfg.bench.name}/{job}: finished, skipped (force=true re-runs it)")
        return
    if variant.learned:
        import torch

        torch.set_num_threads(cfg.torch_threads)
    t0 = time.perf_counter()
    clear_job(out)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.bench.kind == "task_graphs":
        info = run_task_graphs(cfg, out)
    elif variant.learned or variant.methods:
        info = run_evaluation(cfg, variant, out, Path(to_absolute_path(cfg.models_dir)))
    else:
        fail(f"variants.{variant.name}: needs learned: true or a list of methods")
    hc = HydraConfig.get()
    write_metadata(
        out,
        experiment=cfg.bench.name,
        job=job,
        variant=variant.name,
        label=variant.label,
        tags=list(variant.tags),
        seed=int(cfg.seed),
        wall_seconds=time.perf_counter() - t0,
        **info,
        config=plain(cfg),
        variant_config=plain(variant_config(cfg, variant)) if variant.checkpoint is None else None,
        overrides=list(hc.overrides.task),
        choices=dict(hc.runtime.choices),
        argv=sys.argv,
    )
    print(f"{cfg.bench.name}/{job}: done in {time.perf_counter() - t0:.1f} s -> {out}")


if __name__ == "__main__":
    main()
