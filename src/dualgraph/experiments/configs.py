"""Whole-configuration checks of the scripts, before any work: one typed check per config group.

Each group (``env``, ``train``, ``model``, ``algo``, ``eval``, ``bench``, ``control``, ``scenario``, the
scripts' top-level keys) has a table of :class:`Rule` s, one per key, built on the typed records of the
library (:class:`~dualgraph.env.EnvConfig`, :class:`~dualgraph.rl.stages.TrainConfig`,
:class:`~dualgraph.nn.policy.PolicyConfig`, :class:`~dualgraph.rl.ppo.PPOConfig`,
:class:`~dualgraph.physics.control.ControlConfig`): a key the record does not have, a value of the wrong
type, a non-finite number or one outside the documented range is a
:class:`~dualgraph.physics.errors.ValidationError` naming ``group.key`` and the allowed range. The scripts
convert their Hydra config to plain data (``OmegaConf.to_container``) and call :func:`check_train_script`,
:func:`check_benchmark_script` or :func:`check_application`; this module does not import Hydra.

Resource caps (one home): :data:`MAX_K` candidates, :data:`MAX_JOBS` worker processes, :data:`MAX_SEED`,
sizes (:data:`MAX_UAVS`, :data:`MAX_TASKS`, :data:`MAX_HIDDEN`, :data:`MAX_ENVS`), and the estimated
training memory (:func:`training_bytes`) against :func:`memory_limit`.
"""

from __future__ import annotations

import functools
import glob
import math
import os
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, NoReturn

from dualgraph.physics.errors import ValidationError

MAX_K = 1024  # best-of-K candidates of a policy (solve --k, evaluate.py --modes, eval.k, bench.k)
MAX_JOBS = 64  # worker processes (solve --jobs, train.imitation_jobs); also at most 4 per CPU core
MAX_SEED = 2**32 - 1  # seeds are 32-bit unsigned integers
MAX_UAVS = 64  # N of the env / training (the scenario command allows more; the networks are O(N^2))
MAX_TASKS = 128  # M of the env / training / evaluation grids (the multi-size recipe reaches 50)
MAX_HIDDEN = 4096
MAX_ENVS = 4096
MAX_EVAL_SEEDS = 10_000  # test seeds per cell
MAX_UPDATES = 1_000_000  # updates, epochs, rollouts, episodes of one stage
ALLOCATORS = ("kkt", "exact", "sca")
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def max_jobs() -> int:
    """The cap on worker processes: :data:`MAX_JOBS` and 4 per CPU core."""
    return max(1, min(MAX_JOBS, 4 * (os.cpu_count() or 1)))


# ---------------------------------------------------------------------------------------------- rules
@dataclass(frozen=True)
class Rule:
    """The allowed values of one key: ``check(value, field)`` returns the value or raises naming ``field``."""

    check: Callable[[Any, str], Any]
    doc: str = ""


def _range_text(lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False) -> str:
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    return f"{left}{'-inf' if lo is None else _num(lo)}, {'inf' if hi is None else _num(hi)}{right}"


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def integer(lo: int | None = None, hi: int | None = None) -> Rule:
    """An integer (not a bool, not a float) in ``[lo, hi]``."""

    def check(v: Any, f: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValidationError(f, f"must be an integer in {_range_text(lo, hi)}, got {_show(v)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ValidationError(f, f"must be an integer in {_range_text(lo, hi)}, got {_show(v)}")
        return v

    return Rule(check, f"integer in {_range_text(lo, hi)}")


def real(
    lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False
) -> Rule:
    """A finite number in the interval (open ends as flagged)."""
    rng = _range_text(lo, hi, lo_open, hi_open)

    def check(v: Any, f: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValidationError(f, f"must be a finite number in {rng}, got {_show(v)}")
        try:
            x = float(v)
        except OverflowError:
            raise ValidationError(
                f, f"must be a finite number in {rng}, got an integer beyond the float range"
            ) from None
        bad = not math.isfinite(x)
        bad = bad or (lo is not None and (x < lo or (lo_open and x == lo)))
        bad = bad or (hi is not None and (x > hi or (hi_open and x == hi)))
        if bad:
            raise ValidationError(f, f"must be a finite number in {rng}, got {_show(v)}")
        return x

    return Rule(check, f"finite number in {rng}")


def choice(*values: Any) -> Rule:
    def check(v: Any, f: str) -> Any:
        if isinstance(v, bool) or v not in values:
            raise ValidationError(f, f"must be one of {', '.join(map(str, values))}, got {_show(v)}")
        return v

    return Rule(check, "one of " + ", ".join(map(str, values)))


def boolean() -> Rule:
    def check(v: Any, f: str) -> bool:
        if not isinstance(v, bool):
            raise ValidationError(f, f"must be true or false, got {_show(v)}")
        return v

    return Rule(check, "true or false")


def text(pattern: re.Pattern | None = None, nonempty: bool = False) -> Rule:
    def check(v: Any, f: str) -> str:
        if not isinstance(v, str):
            raise ValidationError(f, f"must be a string, got {_show(v)}")
        if nonempty and not v.strip():
            raise ValidationError(f, "must not be empty")
        if pattern is not None and not pattern.match(v):
            raise ValidationError(f, f"must be a plain file name (letters, digits, _ . -), got {_show(v)}")
        return v

    return Rule(check, "a string")


def optional(rule: Rule) -> Rule:
    return Rule(lambda v, f: None if v is None else rule.check(v, f), f"null or {rule.doc}")


def any_value() -> Rule:
    return Rule(lambda v, f: v, "any value")


def list_of(rule: Rule, min_len: int = 0, max_len: int = 1000) -> Rule:
    def check(v: Any, f: str) -> list:
        if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Sequence):
            raise ValidationError(f, f"must be a list of {rule.doc}, got {_show(v)}")
        if not min_len <= len(v) <= max_len:
            raise ValidationError(f, f"must hold {min_len} to {max_len} values, got {len(v)}")
        return [rule.check(x, f"{f}[{i}]") for i, x in enumerate(v)]

    return Rule(check, f"list of {rule.doc}")


def value_or_range(rule: Rule) -> Rule:
    """A value, or a ``[low, high]`` range with ``low <= high`` (drawn per reset)."""

    def check(v: Any, f: str) -> Any:
        if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Sequence):
            return rule.check(v, f)
        if len(v) != 2:
            raise ValidationError(
                f, f"must be a value ({rule.doc}) or a [low, high] range of two, got {_show(v)}"
            )
        lo, hi = rule.check(v[0], f"{f}[0]"), rule.check(v[1], f"{f}[1]")
        if lo > hi:
            raise ValidationError(f, f"must be a [low, high] range with low <= high, got {_show(list(v))}")
        return [lo, hi]

    return Rule(check, f"{rule.doc} or a [low, high] range of them")


def check_group(name: str, data: Any, rules: Mapping[str, Rule], record: type | None = None) -> dict:
    """Check the mapping ``data`` of group ``name`` key by key; returns the checked values.

    A key without a rule (and, given ``record``, not a field of that dataclass) is an unknown key; a
    ``_target_`` key is Hydra's and is kept as is. Raises :class:`ValidationError` naming ``name.key``.
    """
    if not isinstance(data, Mapping):
        raise ValidationError(name, f"must be a mapping of settings, got {_show(data)}")
    known = set(rules) | ({f.name for f in fields(record)} if record is not None else set())
    out: dict[str, Any] = {}
    for key, value in data.items():
        field = f"{name}.{key}" if name else str(key)
        if key == "_target_":
            out[key] = value
            continue
        if key not in known:
            raise ValidationError(field, f"unknown key (known: {', '.join(sorted(known))})")
        out[key] = rules[key].check(value, field) if key in rules else value
    return out


# ---------------------------------------------------------------------------------------------- groups
def check_env(data: Any, name: str = "env") -> dict:
    """The ``env`` group (:class:`~dualgraph.env.EnvConfig`)."""
    from dualgraph.env.config import EnvConfig

    weight = real(0.0, 1e6)
    rules = {
        "n_uavs": integer(1, MAX_UAVS),
        "n_tasks": value_or_range(integer(1, MAX_TASKS)),
        "complexity": value_or_range(real(0.0, 1.0)),
        "reconfigure": boolean(),
        "allocator": choice(*ALLOCATORS),
        "omega1": weight,
        "omega2": weight,
        "omega3": weight,
    }
    return check_group(name, data, rules, EnvConfig)


def check_train(data: Any, name: str = "train") -> dict:
    """The ``train`` group (:class:`~dualgraph.rl.stages.TrainConfig`)."""
    from dualgraph.nn.policy import DEVICES, SPLIT_MODES, TOPOLOGY_MODES
    from dualgraph.rl.stages import TrainConfig

    count = integer(0, MAX_UPDATES)
    rules = {
        "seed": integer(0, MAX_SEED),
        "pretrain_rollouts": integer(1, MAX_UPDATES),
        "pretrain_epochs": count,
        "pretrain_lr": real(0.0, 1.0, lo_open=True),
        "pretrain_encoder": boolean(),
        "imitation_episodes": count,
        "imitation_rounds": integer(0, 1000),
        "imitation_val_episodes": integer(1, MAX_UPDATES),
        "imitation_epochs": integer(1, MAX_UPDATES),
        "imitation_jobs": integer(1, max_jobs()),
        "imitation_dagger_epochs": optional(integer(1, MAX_UPDATES)),
        "imitation_threads": optional(integer(1, 256)),
        "imitation_lr": real(0.0, 1.0, lo_open=True),
        "imitation_labels": choice("exhaustive", "local"),
        "imitation_data": list_of(text(nonempty=True)),
        "init_weights": optional(text(nonempty=True)),
        "assign_updates": count,
        "joint_updates": count,
        "final_topology": choice(*TOPOLOGY_MODES),
        "final_split": choice(*SPLIT_MODES),
        "assign_split": choice(*SPLIT_MODES),
        "select_initial": boolean(),
        "device": choice(*DEVICES),
        "checkpoint_every": integer(1, MAX_UPDATES),
        "validate_seeds": integer(0, MAX_EVAL_SEEDS),
        "validate_n_tasks": list_of(integer(1, MAX_TASKS), 1),
        "validate_complexity": list_of(real(0.0, 1.0), 1),
        "out_dir": text(),
        "env": any_value(),
    }
    out = check_group(name, data, rules, TrainConfig)
    init = out.get("init_weights")
    if init is not None and not os.path.isfile(init):
        raise ValidationError(f"{name}.init_weights", f"no such checkpoint file: {init!r}")
    for i, src in enumerate(out.get("imitation_data") or ()):
        if not glob.glob(src):
            raise ValidationError(f"{name}.imitation_data[{i}]", f"matches no file or directory: {src!r}")
    if out.get("imitation_data"):
        from dualgraph.rl.dataset import read_meta, shard_paths

        for path in shard_paths(out["imitation_data"]):  # a file that is not a shard: named here, not mid-run
            read_meta(path)
    return out


def check_model(data: Any, name: str = "model") -> dict:
    """The ``model`` group (:class:`~dualgraph.nn.policy.PolicyConfig`); ``heads`` must divide ``hidden``."""
    from dualgraph.nn.encoder import ENCODER_KINDS
    from dualgraph.nn.heads import SPLIT_PRIORS
    from dualgraph.nn.policy import FEATURE_SETS, SPLIT_MODES, TOPOLOGY_MODES, PolicyConfig

    d = PolicyConfig()
    rules = {
        "d_task": choice(d.d_task),
        "d_uav": choice(d.d_uav),
        "d_edge": choice(d.d_edge),
        "hidden": integer(1, MAX_HIDDEN),
        "rounds": integer(1, 64),
        "layers": integer(1, 64),
        "heads": integer(1, 64),
        "encoder": choice(*ENCODER_KINDS),
        "topology": choice(*TOPOLOGY_MODES),
        "split": choice(*SPLIT_MODES),
        "concentration": real(0.0, 1e6, lo_open=True),
        "topology_bias": real(-100.0, 100.0),
        "features": choice(*FEATURE_SETS),
        "split_prior": choice(*SPLIT_PRIORS),
        "split_entropy": boolean(),
    }
    out = check_group(name, data, rules, PolicyConfig)
    hidden, heads = out.get("hidden", d.hidden), out.get("heads", d.heads)
    if hidden % heads:
        raise ValidationError(f"{name}.heads", f"must divide {name}.hidden = {hidden}, got {heads}")
    return out


def check_algo(data: Any, name: str = "algo") -> dict:
    """The ``algo`` group (:class:`~dualgraph.rl.ppo.PPOConfig`)."""
    from dualgraph.rl.ppo import BASELINES, PPOConfig

    coef = real(0.0, 1e3)
    rules = {
        "n_envs": integer(1, MAX_ENVS),
        "n_steps": integer(1, 10_000),
        "lr": real(0.0, 1.0, lo_open=True),
        "adam_eps": real(0.0, 1.0, lo_open=True),
        "anneal_lr": boolean(),
        "gamma": real(0.0, 1.0),
        "gae_lambda": real(0.0, 1.0),
        "epochs": integer(1, 10_000),
        "minibatches": integer(1, MAX_ENVS * 10_000),
        "clip_coef": real(0.0, 100.0, lo_open=True),
        "clip_vloss": boolean(),
        "norm_adv": boolean(),
        "ent_coef": coef,
        "vf_coef": coef,
        "pred_coef": coef,
        "max_grad_norm": real(0.0, 1e6, lo_open=True),
        "target_kl": optional(real(0.0, 1e3, lo_open=True)),
        "k_candidates": integer(1, MAX_K),
        "baseline": choice(*BASELINES),
        "group_size": integer(1, MAX_ENVS),
    }
    out = check_group(name, data, rules, PPOConfig)
    d = PPOConfig()
    n_envs, n_steps = out.get("n_envs", d.n_envs), out.get("n_steps", d.n_steps)
    if out.get("baseline", d.baseline) == "shared" and not 2 <= out.get("group_size", d.group_size) <= n_envs:
        raise ValidationError(
            f"{name}.group_size", f"must be in [2, {name}.n_envs = {n_envs}], got {out.get('group_size')}"
        )
    if out.get("minibatches", d.minibatches) > n_envs * n_steps:
        raise ValidationError(
            f"{name}.minibatches",
            f"must be in [1, n_envs x n_steps = {n_envs * n_steps}], got {out['minibatches']}",
        )
    return out


def check_eval(data: Any, name: str = "eval") -> dict:
    """The ``eval`` group of ``scripts/train.py`` (the final evaluation grid and methods)."""
    from dualgraph.baselines import METHOD_NAMES

    rules = {
        "n_seeds": integer(1, MAX_EVAL_SEEDS),
        "n_tasks": list_of(integer(1, MAX_TASKS), 1),
        "complexity": list_of(real(0.0, 1.0), 1),
        "mode": choice("greedy", "sample"),
        "k": integer(1, MAX_K),
        "baselines": list_of(choice(*METHOD_NAMES)),
    }
    return check_group(name, data, rules)


def memory_limit() -> int:
    """Bytes a run may plan to use: half the machine's physical memory (8 GiB where it is unknown)."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 8 * 2**30


def training_bytes(model: Mapping[str, Any], algo: Mapping[str, Any], env: Mapping[str, Any]) -> int:
    """An estimate of the training memory: weights, gradients and Adam moments (4 float32 copies of the
    parameters, counted on the meta device) plus the encoder activations of one rollout (samples x
    (M + N)^2 x hidden x (rounds + layers) float32 values, kept for the backward pass)."""
    import torch

    from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig

    cfg = PolicyConfig(**{k: v for k, v in model.items() if k != "_target_"})
    with torch.device("meta"):
        n_params = sum(p.numel() for p in DualGraphPolicy(cfg).parameters())
    m = env.get("n_tasks", 6)
    m = max(m) if isinstance(m, (list, tuple)) else m
    n = env.get("n_uavs", 5)
    samples = int(algo.get("n_envs", 16)) * max(int(algo.get("n_steps", 8)), int(m))
    acts = samples * (int(m) + int(n)) ** 2 * cfg.hidden * (cfg.rounds + cfg.layers)
    return 4 * (4 * n_params + acts)


def check_memory(model: Mapping, algo: Mapping, env: Mapping, name: str = "model") -> None:
    """Refuse a training whose :func:`training_bytes` exceed :func:`memory_limit`, with the estimate."""
    need, limit = training_bytes(model, algo, env), memory_limit()
    if need > limit:
        raise ValidationError(
            f"{name}.hidden / algo.n_envs / env sizes",
            f"the training would need about {need / 2**30:.1f} GiB (weights, Adam state and one rollout's "
            f"activations), more than the {limit / 2**30:.1f} GiB allowed (half the memory)",
        )


# ---------------------------------------------------------------------------------------------- scripts
def check_run_keys(cfg: Mapping[str, Any]) -> dict:
    """The top-level keys ``scripts/train.py`` and ``scripts/benchmark.py`` read (others pass)."""
    from dualgraph.nn.policy import DEVICES, SPLIT_MODES, TOPOLOGY_MODES

    rules = {
        "seed": integer(0, MAX_SEED),
        "split": choice(*SPLIT_MODES),
        "topology": choice(*TOPOLOGY_MODES),
        "resume": optional(text(nonempty=True)),
        "save_to": optional(text(nonempty=True)),
        "save_name": text(NAME),
        "progress": boolean(),
        "device": choice(*DEVICES),
        "torch_threads": integer(1, 256),
        "overwrite": boolean(),
    }
    return {k: rules[k].check(v, k) for k, v in cfg.items() if k in rules}


def check_training_groups(cfg: Mapping[str, Any]) -> None:
    """``env``, ``train``, ``model``, ``algo`` and the memory the training would need."""
    env = check_env(cfg.get("env", {}))
    check_train(cfg.get("train", {}))
    model = check_model(cfg.get("model", {}))
    algo = check_algo(cfg.get("algo", {}))
    check_memory(model, algo, env)


def check_train_script(cfg: Mapping[str, Any]) -> None:
    """Everything ``scripts/train.py`` reads, before it trains (plain data of its Hydra config)."""
    check_run_keys(cfg)
    check_training_groups(cfg)
    check_eval(cfg.get("eval", {}))


def check_labels(cfg: Mapping[str, Any]) -> dict:
    """Everything ``scripts/make_labels.py`` reads (the top level of ``configs/labels.yaml`` with its
    ``size`` group merged in); unknown keys are errors naming them."""
    from dualgraph.rl.imitation import LABELS

    rules = {
        "n_uavs": integer(1, MAX_UAVS),
        "n_tasks": value_or_range(integer(1, MAX_TASKS)),
        "complexity": value_or_range(real(0.0, 1.0)),
        "episodes": integer(1, 1_000_000),
        "shard": integer(0, 1_000_000),
        "seed": integer(0, MAX_SEED),
        "split": choice("train", "val"),
        "labels": choice(*LABELS),
        "exhaustive_upto": integer(0, MAX_TASKS),
        "refine": integer(0, 100),
        "max_states": integer(0, MAX_TASKS * 100),
        "policy": optional(text(nonempty=True)),
        "jobs": integer(1, max_jobs()),
        "out": text(nonempty=True),
        "overwrite": boolean(),
        "progress": boolean(),
        "reconfigure": boolean(),
        "allocator": choice(*ALLOCATORS),
        "omega1": real(0.0, 1e6),
        "omega2": real(0.0, 1e6),
    }
    extra = sorted(k for k in cfg if k not in rules and k != "hydra")
    if extra:
        raise ValidationError(extra[0], f"unknown key of scripts/make_labels.py (known: {', '.join(rules)})")
    return {k: rules[k].check(v, k) for k, v in cfg.items() if k in rules}


def check_bench(data: Any, name: str = "bench") -> dict:
    """The ``bench`` group of ``scripts/benchmark.py`` (its grids, seeds and policy modes)."""
    grid = {
        "n_uavs": list_of(integer(1, MAX_UAVS), 1),
        "n_tasks": list_of(integer(1, MAX_TASKS), 1),
        "complexity": list_of(real(0.0, 1.0), 1),
    }

    def grids(v: Any, f: str) -> list:
        rows = list_of(any_value(), 1).check(v, f)
        return [check_group(f"{f}[{i}]", g, grid) for i, g in enumerate(rows)]

    rules = {
        "name": text(NAME),
        "kind": choice("evaluate", "task_graphs"),
        "n_eval_seeds": integer(1, MAX_EVAL_SEEDS),
        "grids": Rule(grids, "a list of grids"),
        "reconfigure": optional(boolean()),
        "prediction": boolean(),
        "mode": choice("greedy", "sample"),
        "k": integer(1, MAX_K),
        "selector": choice("predictor", "simulator"),
    }
    if not isinstance(data, Mapping):
        raise ValidationError(name, f"must be a mapping of settings, got {_show(data)}")
    return {k: rules[k].check(v, f"{name}.{k}") for k, v in data.items() if k in rules}


def check_benchmark_script(cfg: Mapping[str, Any], learned: bool) -> None:
    """Everything ``scripts/benchmark.py`` reads for one job; the training groups only when the variant
    trains (``learned``)."""
    check_run_keys(cfg)
    check_bench(cfg.get("bench", {}))
    check_env(cfg.get("env", {}))
    for key in ("force", "aggregate", "progress"):
        if key in cfg:
            boolean().check(cfg[key], key)
    if learned:
        check_training_groups(cfg)


# ---------------------------------------------------------------------------------------------- application
def check_control(data: Any, name: str = "control") -> dict:
    """The ``control`` group (:class:`~dualgraph.physics.control.ControlConfig`, units m, s)."""
    from dualgraph.physics.control.dynamics import ControlConfig

    pos = real(0.0, 1e6, lo_open=True)
    rules = {
        "kp": pos,
        "kv": pos,
        "d_min": real(0.0, 100.0, lo_open=True),
        "k0": pos,
        "k1": pos,
        "sensing_range": real(0.0, 1e6, lo_open=True),
        "dt": real(1e-3, 1.0),
        "arrive_tol": pos,
        "arrive_speed": pos,
        "ref_accel": real(0.0, 1.0, lo_open=True),
        "lag": pos,
        "bias": real(0.0, 1e6),
        "bias_range": real(0.0, 1e6),
        "bias_cone": real(-1.0, 1.0),
    }
    return check_group(name, data, rules, ControlConfig)


MAX_FRAMES = 20_000  # image frames of one plan (sum over tasks of round(L_m / frame_size))
MIN_FRAME_SIZE = 1e-3  # Mbit


def check_application(cfg: Mapping[str, Any], extra: Mapping[str, Rule] | None = None) -> dict:
    """The keys of ``scripts/nl2exec.py`` (and, with ``extra``, of ``scripts/sim3d.py``): text, language
    model, seed, scenario, decision method / checkpoint / allocator, control loop, frame size. Unknown
    top-level keys are refused."""
    from dualgraph.baselines import METHOD_NAMES

    scenario = {
        "n_uavs": integer(1, MAX_UAVS),
        "formation": choice("random", "line"),
        "spacing": real(0.0, 1e3, lo_open=True),
    }
    llm = {
        "_target_": any_value(),
        "base_url": optional(text(nonempty=True)),
        "model": text(nonempty=True),
        "api_key_env": text(nonempty=True),
        "timeout": real(0.0, 3600.0, lo_open=True),
        "max_retries": integer(0, 10),
    }
    rules = {
        "text": text(nonempty=True),
        "llm": Rule(lambda v, f: check_group(f, v, llm), "the language model"),
        "seed": integer(0, MAX_SEED),
        "scenario": Rule(lambda v, f: check_group(f, v, scenario), "the scenario"),
        "method": choice(*METHOD_NAMES),
        "checkpoint": optional(text(nonempty=True)),
        "allocator": choice(*ALLOCATORS),
        "control": Rule(lambda v, f: check_control(v, f), "the control loop"),
        "frame_size": real(MIN_FRAME_SIZE, 1e6),
        **(extra or {}),
    }
    return check_group("", cfg, rules)


def check_frames(scenario: Any, frame_size: float, field: str = "frame_size") -> int:
    """The number of image frames of ``scenario``'s tasks
    (:func:`~dualgraph.physics.control.execution.frame_counts`): refused above :data:`MAX_FRAMES`."""
    from dualgraph.physics.control.execution import frame_counts

    n = sum(frame_counts(scenario, frame_size))
    if n > MAX_FRAMES:
        raise ValidationError(
            field, f"{frame_size:g} Mbit per frame gives {n} frames for this plan, more than {MAX_FRAMES}"
        )
    return n


# ---------------------------------------------------------------------------------------------- exit path
def one_line(message: str, limit: int = 400) -> str:
    """A message as one line of at most ``limit`` characters."""
    msg = " ".join(part.strip() for part in str(message).splitlines() if part.strip())
    return msg if len(msg) <= limit else msg[: limit - 3] + "..."


def fail(message: str) -> NoReturn:
    """Print ``error: <message>`` as one line on stderr and exit with code 2."""
    print(f"error: {one_line(message)}", file=sys.stderr, flush=True)
    raise SystemExit(2)


def exit_on_error(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a script's entry point: a :class:`ValidationError` (a bad key, file, checkpoint or text; the
    language model's :class:`~dualgraph.language.llm.LLMError`) exits 2 with one line instead of a
    traceback."""
    from dualgraph.language.llm import LLMError

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (ValidationError, LLMError) as e:
            fail(str(e))

    return wrapper
