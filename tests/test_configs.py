"""Every config group option composes with the main config and instantiates (the Hydra compose API)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

from dualgraph import generate_scenario
from dualgraph.baselines import METHOD_NAMES, Method, make_method
from dualgraph.env import EnvConfig, UAVTaskAllocationEnv
from dualgraph.nn.policy import PolicyConfig
from dualgraph.rl.ppo import PPOConfig
from dualgraph.rl.stages import TrainConfig

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIGS / group).glob("*.yaml"))


def composed(*overrides: str):
    with initialize_config_dir(str(CONFIGS), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize(
    ("group", "name"),
    [(g, n) for g in ("model", "algo", "train", "env", "recipe") for n in options(g)],
)
def test_group_option_composes_and_instantiates(group, name):
    cfg = composed(f"{group}={name}")
    assert isinstance(instantiate(cfg.model), PolicyConfig)
    assert isinstance(instantiate(cfg.algo), PPOConfig)
    env = instantiate(cfg.env, _convert_="all")
    assert isinstance(env, EnvConfig)
    train = instantiate(cfg.train, seed=0, out_dir="unused", env=env.to_kwargs())
    assert isinstance(train, TrainConfig) and train.env == env.to_kwargs()


def test_env_config_is_the_plain_env_group():
    cfg = composed("env.n_tasks=[1,3]", "env.reconfigure=false")
    plain = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if k != "_target_"}
    kwargs = instantiate(cfg.env, _convert_="all").to_kwargs()
    assert kwargs == plain and list(kwargs) == list(plain)
    assert kwargs["n_tasks"] == [1, 3] and kwargs["reconfigure"] is False
    env = UAVTaskAllocationEnv(**kwargs)
    assert env.reconfigure is False
    assert EnvConfig().to_kwargs() == {**instantiate(composed().env, _convert_="all").to_kwargs()}


@pytest.mark.parametrize("name", options("baseline"))
def test_baseline_config_instantiates_the_named_method(name):
    cfg = composed(f"+baseline={name}")
    method = instantiate(cfg.baseline)
    assert isinstance(method, Method) and method.name == name
    sc = generate_scenario(np.random.default_rng(3), 4, 3, 0.5)
    assert method.decide(sc) == make_method(name).decide(sc)


def test_every_baseline_name_has_a_config():
    assert options("baseline") == sorted(METHOD_NAMES)


def test_a_sweep_variant_with_the_default_recipe_trains_what_train_py_composes():
    """``variants.<name>.recipe: default`` in a sweep (which composes the paper recipe) gives the same model,
    algo and train settings as ``scripts/train.py`` with the default recipe at the budget the committed
    experiment results were trained with (recipe=default, train=short: ``bench.recipe_train``)."""
    import importlib.util

    from dualgraph.experiments import Variant

    spec = importlib.util.spec_from_file_location("benchmark", CONFIGS.parent / "scripts" / "benchmark.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    ref, exp = composed("train=short"), composed("experiment=completion")
    assert exp.recipe_name == "paper"
    variant = Variant.from_dict("default", OmegaConf.to_container(exp.variants.default))
    got = bench.variant_config(exp, variant)
    for key in ("model", "algo", "train"):
        want = OmegaConf.to_container(ref[key], resolve=True)
        assert OmegaConf.to_container(got[key], resolve=True) == want
    assert got.recipe_name == "default"
