"""Observation space and observation builder of :class:`dualgraph.env.UAVTaskAllocationEnv` (renderers:
:mod:`dualgraph.env.render`).

Everything the policy sees is a fixed-shape ``float32`` array, padded to ``M_max`` tasks and ``N_max`` UAVs,
scaled to O(1) by the constants below and clipped to ``[-OBS_BOUND, OBS_BOUND]`` (masks are 0/1). Time
quantities are relative to the current decision time ``now`` and divided by :data:`TIME_SCALE`.

The static part of an observation (scenario attributes, adjacency, edge features, masks) is built once per
scenario and cached on the scenario object (like the timeline's constants); a step only copies it and writes
the dynamic columns.
"""

from __future__ import annotations

import functools
import math
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from dualgraph.physics.channel import full_band_rates
from dualgraph.physics.scenario import TASK_COLUMNS, UAV_COLUMNS, TaskCol, UavCol

if TYPE_CHECKING:
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline import Timeline

# ---------------------------------------------------------------------------------------------- scaling
POS_SCALE = 100.0  # m (area side)
RADIUS_SCALE = 10.0  # m
DATA_SCALE = 16.0  # Mbit (max L_m)
CYCLES_SCALE = 10.0  # Gcycles/Mbit (max c_m)
TIME_SCALE = 58.0  # s (max deadline): deadlines, ready / start / finish / queue times, `now`
VEL_SCALE = 14.0  # m/s (max v_max): velocity and v_max
SENSE_SCALE = 8.0  # Mbit/s (rho_sen)
PMAX_SCALE = 1.65  # W
BMAX_SCALE = 42.0  # MHz
FREQ_SCALE = 14.0  # GHz
ACC_SCALE = 4.0  # m/s^2
LOG_GAIN_SCALE = 4.0  # edge feature 0 is log10(g_ij) / 4 (g = 1e4 at 1 m -> 1.0)
RATE_SCALE = 100.0  # Mbit/s: link_rate
OBS_BOUND = 100.0  # every feature is clipped to [-OBS_BOUND, OBS_BOUND]

TASK_FEATURES = (
    "x",  # centre / POS_SCALE                              (eqTaskFeature q_m)
    "y",
    "radius",  # / RADIUS_SCALE
    "data",  # L_m / DATA_SCALE
    "cycles_per_bit",  # c_m / CYCLES_SCALE
    "weight",  # w_m
    "deadline",  # tau_m / TIME_SCALE (absolute)
    "active",  # delta_act: started sensing, not finished by now
    "completed",  # delta_cmp: finished by now
    "slack",  # (tau_m - now) / TIME_SCALE
    "ready_known",  # every predecessor's finish time is known
    "until_ready",  # max(r_m - now, 0) / TIME_SCALE (0 if unknown)
    "since_start",  # (now - S_m) / TIME_SCALE for started tasks, else 0
    "until_finish",  # max(F_m - now, 0) / TIME_SCALE once F_m is known, else 0
)
UAV_FEATURES = (
    "x",  # position once the current sensing job is done / POS_SCALE (eqUavFeature p_i)
    "y",
    "vx",  # / VEL_SCALE
    "vy",
    "sense_rate",  # / SENSE_SCALE
    "p_max",  # / PMAX_SCALE
    "b_max",  # / BMAX_SCALE
    "cpu_freq",  # / FREQ_SCALE
    "kappa",
    "v_max",  # / VEL_SCALE
    "a_max",  # / ACC_SCALE
    "sensing_busy",  # max(Omega_sen - now, 0) / TIME_SCALE: time until free for sensing
    "compute_busy",  # max(Omega_cmp - now, 0) / TIME_SCALE: time until the arrived blocks are computed
)
# mypy cannot list members built from a comprehension; the names are TASK_FEATURES / UAV_FEATURES upper-cased
TaskFeature = IntEnum("TaskFeature", [(f.upper(), k) for k, f in enumerate(TASK_FEATURES)])  # type: ignore[misc]
"""Column index of ``task_features`` by name (``TaskFeature.DATA == 3``)."""
UavFeature = IntEnum("UavFeature", [(f.upper(), k) for k, f in enumerate(UAV_FEATURES)])  # type: ignore[misc]
"""Column index of ``uav_features`` by name (``UavFeature.V_MAX == 9``)."""
N_STATIC_TASK = len(TASK_COLUMNS)  # the first columns are Scenario.task_array's, scaled
N_STATIC_UAV = len(UAV_COLUMNS)
assert TASK_FEATURES[:N_STATIC_TASK] == TASK_COLUMNS and UAV_FEATURES[:N_STATIC_UAV] == UAV_COLUMNS
_TASK_SCALE = np.array([POS_SCALE, POS_SCALE, RADIUS_SCALE, DATA_SCALE, CYCLES_SCALE, 1.0, TIME_SCALE])
_UAV_SCALE = np.array(
    [POS_SCALE, POS_SCALE, VEL_SCALE, VEL_SCALE, SENSE_SCALE, PMAX_SCALE, BMAX_SCALE, FREQ_SCALE, 1.0]
    + [VEL_SCALE, ACC_SCALE]
)
_MASKS = ("task_mask", "pending", "ready", "finished")


def observation_space(max_tasks: int, max_uavs: int) -> spaces.Dict:
    """The ``Dict`` observation space for ``M_max = max_tasks``, ``N_max = max_uavs``."""
    mt, nu = max_tasks, max_uavs
    n_pairs = nu * (nu - 1) // 2

    def box(shape: tuple[int, ...], lo: float = -OBS_BOUND, hi: float = OBS_BOUND) -> spaces.Box:
        return spaces.Box(lo, hi, shape, dtype=np.float32)

    return spaces.Dict(
        {
            "task_features": box((mt, len(TASK_FEATURES))),  # [M, F_task]
            "uav_features": box((nu, len(UAV_FEATURES))),  # [N, F_uav]
            "edge_features": box((nu, nu, 2)),  # [N, N, 2]: log10(g)/4, rho_LOS on candidate links
            "link_rate": box((nu, nu), 0.0, OBS_BOUND),  # [N, N]: full-band rate R1_ij / RATE_SCALE
            "task_adj": box((mt, mt), 0.0, 1.0),  # [M, M]: A_Task[p, m] = 1 iff m after p
            "candidate_adj": box((nu, nu), 0.0, 1.0),  # [N, N]
            "topology_mask": box((n_pairs,), 0.0, 1.0),  # [N(N-1)/2] candidate pairs, triu order
            "started_uav": box((mt, nu), 0.0, 1.0),  # [M, N] one-hot sensing UAV of started tasks
            "task_mask": box((mt,), 0.0, 1.0),
            "pending": box((mt,), 0.0, 1.0),
            "ready": box((mt,), 0.0, 1.0),
            "finished": box((mt,), 0.0, 1.0),
            "uav_mask": box((nu,), 0.0, 1.0),
            "time": box((1,), 0.0, OBS_BOUND),
        }
    )


class _Layout:
    """Scenario-independent helpers for the padded sizes: topology pairs and zero templates."""

    def __init__(self, max_tasks: int, max_uavs: int):
        self.iu, self.ju = np.triu_indices(max_uavs, 1)
        self.pairs = list(zip(self.iu.tolist(), self.ju.tolist(), strict=True))
        self.pair_index = np.full((max_uavs, max_uavs), -1, dtype=np.int64)
        self.pair_index[self.iu, self.ju] = self.pair_index[self.ju, self.iu] = np.arange(len(self.iu))
        self.zeros_tasks = np.zeros(max_tasks, dtype=np.float32)
        self.zeros_started = np.zeros((max_tasks, max_uavs), dtype=np.float32)


@functools.lru_cache(maxsize=16)
def _layout(max_tasks: int, max_uavs: int) -> _Layout:
    return _Layout(max_tasks, max_uavs)


class ObsStatic:
    """Per-scenario static observation parts (padded, float32) and action helpers.

    Attributes:
        arrays: static observation arrays by key (copied into each observation).
        iu, ju / pairs: the ``np.triu_indices(N_max, 1)`` pairs; ``pair_candidate``: which are candidates.
        pair_index: ``[N_max, N_max]`` index of pair ``(i, j)`` in the topology vector (-1 on the diagonal).
    """

    def __init__(self, scenario: Scenario, max_tasks: int, max_uavs: int):
        m, n = scenario.n_tasks, scenario.n_uavs
        lay = _layout(max_tasks, max_uavs)
        self.iu, self.ju, self.pairs, self.pair_index = lay.iu, lay.ju, lay.pairs, lay.pair_index
        self.zeros_tasks, self.zeros_started = lay.zeros_tasks, lay.zeros_started
        self.n_tasks, self.n_uavs = m, n
        self.deadline = scenario.task_array[:, TaskCol.DEADLINE].tolist()
        tf = np.zeros((max_tasks, len(TASK_FEATURES)), dtype=np.float32)
        tf[:m, :N_STATIC_TASK] = scenario.task_array / _TASK_SCALE
        uf = np.zeros((max_uavs, len(UAV_FEATURES)), dtype=np.float32)
        uf[:n, :N_STATIC_UAV] = scenario.uav_array / _UAV_SCALE
        ef = np.zeros((max_uavs, max_uavs, 2), dtype=np.float32)
        ca = np.zeros((max_uavs, max_uavs), dtype=np.float32)
        for lk in scenario.links:
            i, j = lk.i, lk.j
            ef[i, j, 0] = ef[j, i, 0] = math.log10(lk.gain) / LOG_GAIN_SCALE
            ef[i, j, 1] = ef[j, i, 1] = lk.los
            ca[i, j] = ca[j, i] = 1.0
        lr = np.zeros((max_uavs, max_uavs), dtype=np.float32)  # candidate links only
        ua = scenario.uav_array
        r1 = full_band_rates(
            ua[:, UavCol.B_MAX], ua[:, UavCol.P_MAX], scenario.eq_gain_matrix, scenario.params.N0
        )
        lr[:n, :n] = np.where(ca[:n, :n] > 0, r1, 0.0) / RATE_SCALE
        ta = np.zeros((max_tasks, max_tasks), dtype=np.float32)
        for p, q in scenario.deps:
            ta[p, q] = 1.0
        self.pair_candidate = ca[self.iu, self.ju] > 0  # [P] bool
        self.pair_candidate_list = self.pair_candidate.tolist()
        task_mask = np.zeros(max_tasks, dtype=np.float32)
        task_mask[:m] = 1.0
        uav_mask = np.zeros(max_uavs, dtype=np.float32)
        uav_mask[:n] = 1.0
        for a in (tf, uf, ef, lr):
            np.clip(a, -OBS_BOUND, OBS_BOUND, out=a)
        self.arrays = {
            "task_features": tf,
            "uav_features": uf,
            "edge_features": ef,
            "link_rate": lr,
            "task_adj": ta,
            "candidate_adj": ca,
            "topology_mask": self.pair_candidate.astype(np.float32),
            "task_mask": task_mask,
            "uav_mask": uav_mask,
        }


def obs_static(scenario: Scenario, max_tasks: int, max_uavs: int) -> ObsStatic:
    """The cached :class:`ObsStatic` of ``scenario`` for these padded sizes."""
    return scenario.memo(("env_obs", max_tasks, max_uavs), lambda sc: ObsStatic(sc, max_tasks, max_uavs))


def build_observation(st: ObsStatic, tl: Timeline) -> dict[str, np.ndarray]:
    """The observation at ``tl.now``, in new arrays (see :data:`TASK_FEATURES`, :data:`UAV_FEATURES`)."""
    now, inv_t, bound = tl.now, 1.0 / TIME_SCALE, OBS_BOUND
    m_count, n = st.n_tasks, st.n_uavs
    start, finish, ready, deadline, assign = tl.start, tl.finish, tl.ready, st.deadline, tl.assign
    feats, pend, rdy, done_l, started_at = [], [], [], [], []  # feats: TASK_FEATURES[N_STATIC_TASK:]
    for m in range(m_count):
        s, f = start[m], finish[m]
        slack = (deadline[m] - now) * inv_t
        if s is None:
            r = ready[m]
            if r is None:
                feats.append((0.0, 0.0, slack, 0.0, 0.0, 0.0, 0.0))
                rdy.append(0.0)
            else:
                feats.append((0.0, 0.0, slack, 1.0, (r - now) * inv_t if r > now else 0.0, 0.0, 0.0))
                rdy.append(1.0 if r <= now else 0.0)
            pend.append(1.0)
            done_l.append(0.0)
        else:
            done = 1.0 if f is not None and f <= now else 0.0
            until = (f - now) * inv_t if f is not None and f > now else 0.0
            feats.append((1.0 - done, done, slack, 1.0, 0.0, (now - s) * inv_t, until))
            pend.append(0.0)
            rdy.append(0.0)
            done_l.append(done)
            started_at.append((m, assign[m]))
    a = st.arrays
    tf = a["task_features"].copy()
    dyn = tf[:m_count, N_STATIC_TASK:]  # [M, 7] view
    dyn[:] = feats
    np.clip(dyn, -bound, bound, out=dyn)
    pending = st.zeros_tasks.copy()
    pending[:m_count] = pend
    rdy_mask = st.zeros_tasks.copy()
    rdy_mask[:m_count] = rdy
    done_mask = st.zeros_tasks.copy()
    done_mask[:m_count] = done_l
    started = st.zeros_started.copy()
    for m, i in started_at:
        started[m, i] = 1.0
    uf = a["uav_features"].copy()
    uf[:n, :2] = tl.pos
    uf[:n, :2] *= 1.0 / POS_SCALE
    uf[:n, N_STATIC_UAV:] = [
        ((o - now) * inv_t if o > now else 0.0, (c - now) * inv_t if c > now else 0.0)
        for o, c in zip(tl.omega_sen, tl.omega_cmp, strict=True)
    ]
    np.clip(uf, -bound, bound, out=uf)
    return {
        "task_features": tf,
        "uav_features": uf,
        "edge_features": a["edge_features"].copy(),
        "link_rate": a["link_rate"].copy(),
        "task_adj": a["task_adj"].copy(),
        "candidate_adj": a["candidate_adj"].copy(),
        "topology_mask": a["topology_mask"].copy(),
        "started_uav": started,
        "task_mask": a["task_mask"].copy(),
        "pending": pending,
        "ready": rdy_mask,
        "finished": done_mask,
        "uav_mask": a["uav_mask"].copy(),
        "time": np.array([min(now / TIME_SCALE, OBS_BOUND)], dtype=np.float32),
    }
