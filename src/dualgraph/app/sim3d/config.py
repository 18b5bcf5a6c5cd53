"""The whole configuration of ``scripts/sim3d.py`` checked before any work (:func:`check_sim3d`): the
application keys (:func:`dualgraph.experiments.configs.check_application`) plus ``sim``, ``detector``,
``mode`` and the experiment's paths, with documented caps on the physics rate and the flight time."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dualgraph.app.sim3d.detect import ColourDetector
from dualgraph.app.sim3d.records import SimConfig
from dualgraph.experiments.configs import (
    Rule,
    any_value,
    boolean,
    check_application,
    check_group,
    choice,
    integer,
    optional,
    real,
    text,
)
from dualgraph.physics.errors import ValidationError

MAX_HZ = 2000.0  # physics steps per second of the 3-D simulation
MAX_T_MAX = 3600.0  # s of simulated flight
MAX_PIXELS = 1024  # camera width / height


def check_sim(data: Any, name: str = "sim") -> SimConfig:
    """The ``sim`` group as a :class:`SimConfig` (every number finite and in range)."""
    pos = real(0.0, 1e3, lo_open=True)
    camera = {
        "width": integer(8, MAX_PIXELS),
        "height": integer(8, MAX_PIXELS),
        "fov": real(10.0, 150.0),
        "near": real(0.0, 10.0, lo_open=True),
        "far": real(1.0, 1e4),
    }
    rules = {
        "hz": real(0.0, MAX_HZ, lo_open=True),
        "cruise_altitude": real(3.0, 500.0),
        "climb_speed": real(0.0, 50.0, lo_open=True),
        "kp_z": pos,
        "kv_z": pos,
        "alt_tol": pos,
        "tilt_limit": real(0.0, 90.0, lo_open=True, hi_open=True),
        "t_max": optional(real(0.0, MAX_T_MAX, lo_open=True)),
        "camera": Rule(lambda v, f: check_group(f, v, camera), "the camera"),
        "target_size": real(0.0, 100.0, lo_open=True),
        "target_height": real(0.0, 100.0, lo_open=True),
        "match_tol": pos,
        "quad": any_value(),
    }
    plain = check_group(name, data, rules, SimConfig)
    try:
        return SimConfig.from_dict(plain)
    except (TypeError, ValueError) as e:
        raise ValidationError(name, str(e).removeprefix("SimConfig.")) from None


def check_detector(data: Any, name: str = "detector") -> ColourDetector:
    rules = {"min_red": integer(0, 255), "ratio": real(1.0, 1e3, lo_open=True), "min_area": integer(1, 10**6)}
    return ColourDetector(**check_group(name, data, rules, ColourDetector))


def check_sim3d(cfg: Mapping[str, Any]) -> tuple[SimConfig, ColourDetector]:
    """Everything ``scripts/sim3d.py`` reads (plain data of its Hydra config); returns the checked
    :class:`SimConfig` and detector. ``control.dt * sim.hz`` must be a whole number of physics steps."""
    extra = {
        "mode": choice("run", "experiment", "plot"),
        "quick": boolean(),
        "quick_text": text(nonempty=True),
        "graph": optional(text(nonempty=True)),
        "save_frames": boolean(),
        "sim": any_value(),
        "detector": any_value(),
        "sweep": Rule(
            lambda v, f: check_group(f, v, dict.fromkeys(v, any_value()) if isinstance(v, Mapping) else {}),
            "overrides of bench.sim3d",
        ),
        "results_dir": text(nonempty=True),
        "figure": text(nonempty=True),
        "overwrite": boolean(),
    }
    check_application(cfg, extra)
    sim = check_sim(cfg.get("sim", {}))
    detector = check_detector(cfg.get("detector", {}))
    dt = float(cfg.get("control", {}).get("dt", 0.05))
    n_sub = round(dt * sim.hz)
    if n_sub < 1 or abs(n_sub - dt * sim.hz) > 1e-6:
        raise ValidationError(
            "control.dt", f"must be a whole number of physics steps (1/sim.hz = 1/{sim.hz:g} s), got {dt:g}"
        )
    return sim, detector
