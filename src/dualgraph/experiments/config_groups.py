"""Which Hydra config groups of ``configs/`` each script uses (:data:`SCRIPT_GROUPS`): its ``--help`` lists
only those (the ``dualgraph_groups`` resolver in the help template of ``configs/config.yaml``), and a group
of another script is an error naming that script (:func:`foreign_groups`), instead of a silently changed
run (``train.py experiment=completion`` used to switch the recipe to the benchmark's)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

SCRIPT_GROUPS: dict[str, tuple[str, ...]] = {
    "train": ("env", "model", "algo", "train", "recipe", "baseline"),
    "benchmark": ("env", "model", "algo", "train", "recipe", "experiment"),
    "nl2exec": (),
    "sim3d": (),
    "make_labels": ("size",),
}
"""Script (``scripts/<name>.py``) -> the config groups it reads. ``baseline`` is an optional group
(``+baseline=NAME`` adds one baseline to train.py's final evaluation)."""

RESOLVER = "dualgraph_groups"


def owners(group: str) -> list[str]:
    """The scripts that use ``group`` (``scripts/<name>.py``)."""
    return [f"scripts/{s}.py" for s, groups in SCRIPT_GROUPS.items() if group in groups]


def foreign_groups(script: str, choices: Mapping[str, Any]) -> list[str]:
    """One sentence per config group chosen (``HydraConfig.get().runtime.choices``, non-null) that
    ``script`` does not use, naming the script that does; empty when every chosen group is the script's."""
    own = SCRIPT_GROUPS[script]
    notes = []
    for group, option in choices.items():
        if option is None or group.startswith("hydra") or group in own:
            continue
        users = owners(group)
        where = f"it is a config group of {' and '.join(users)}" if users else "no script uses it"
        notes.append(
            f"{group}={option}: scripts/{script}.py has no config group {group!r} ({where}); "
            f"scripts/{script}.py's groups: {', '.join(own)}"
        )
    return notes


def group_listing(script: str, configs: str | Path) -> str:
    """The ``--help`` text of ``script``'s config groups: each with its options (the YAML files of
    ``configs/<group>/``), then the groups of other scripts, which it refuses."""
    root = Path(configs)
    own = SCRIPT_GROUPS.get(script)
    if own is None:
        return f"(no config groups are known for {script}.py)"
    lines = [] if own else [f"(none: {script}.py's settings are plain keys, e.g. seed=1)"]
    for group in own:
        options = sorted(p.stem for p in (root / group).glob("*.yaml"))
        if group == "experiment":
            options = [o for o in options if o != "base"]  # the experiments' shared settings
        lines.append(f"{group}: {', '.join(options)}")
    others = sorted({g for gs in SCRIPT_GROUPS.values() for g in gs} - set(own))
    if others:
        refused = "; ".join(f"{g} ({', '.join(owners(g))})" for g in others)
        lines += ["", f"Not {script}.py's (an error here): {refused}"]
    return "\n".join(lines)


def refuse_foreign_groups(script: str) -> None:
    """In a Hydra run of ``scripts/<script>.py``: exit with status 2 and one ``error:`` line per chosen
    config group of another script (:func:`foreign_groups`), before anything runs."""
    import sys

    from hydra.core.hydra_config import HydraConfig

    notes = foreign_groups(script, HydraConfig.get().runtime.choices)
    if notes:
        print("\n".join(f"error: {n}" for n in notes), file=sys.stderr)
        raise SystemExit(2)


def register_help_resolver(configs: str | Path) -> None:
    """Register the ``dualgraph_groups`` OmegaConf resolver (``${dualgraph_groups:${hydra.job.name}}`` in the
    help template) for the config directory ``configs``; call it before ``hydra.main`` composes."""
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver(
        RESOLVER, lambda script: group_listing(str(script), configs), replace=True, use_cache=False
    )
