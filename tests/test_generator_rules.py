"""Pinned rules of the objective, the scenario generator and the channel (docs/design.md#scenario,
docs/design.md#allocation, docs/design.md#learning).

Each test states one rule with hand-worked numbers and fails if that rule is changed in
``dualgraph.physics`` (the mutants of the mutation run, ``make mutation``).
"""

from __future__ import annotations

import numpy as np
import pytest

from dualgraph import UAV, Decision, Params, Scenario, Task, simulate
from dualgraph.physics.channel import full_band_rates
from dualgraph.physics.generator import ScenarioConfig, candidate_pairs, generate_scenario, n_dag_edges
from dualgraph.physics.objective import (
    DEFAULT_WEIGHTS,
    LAMBDA2_TOL,
    algebraic_connectivity,
    is_connected,
    objective,
)

# ---------------------------------------------------------------- objective


def test_objective_counts_completed_tasks_not_their_weights():
    """Eq. eqTerminalReward: ``omega_1 N_succ - omega_2 T_total``, ``N_succ`` the number of tasks done by
    their deadline (weights do not enter). One UAV (f = 8 GHz) at the centre of task 0 (L = 8, weight 3,
    deadline 10) and task 1 at (0, 0) too (L = 8, weight 0.5, deadline 3): task 0 sensed [0, 1], computed
    [1, 2]; task 1 sensed [1, 2], computed [2, 3]. F = (2, 3), both on time: N_succ = 2 (weighted 3.5),
    makespan 3 -> 1 * 2 - 0.05 * 3 = 1.85; with omega = (2, 0.1): 4 - 0.3 = 3.7."""
    uav = UAV(pos=(0.0, 0.0), sense_rate=8.0, cpu_freq=8.0)
    tasks = (
        Task(center=(0.0, 0.0), radius=0.0, data=8.0, cycles_per_bit=1.0, weight=3.0, deadline=10.0),
        Task(center=(0.0, 0.0), radius=0.0, data=8.0, cycles_per_bit=1.0, weight=0.5, deadline=3.0),
    )
    sc = Scenario(uavs=(uav,), tasks=tasks, deps=(), links=(), params=Params())
    out = simulate(sc, Decision(assign=(0, 0), topology=(), split=(((0, 1.0),), ((0, 1.0),))), rates={})
    assert out.finish == (2.0, 3.0) and out.n_success == 2 and out.weighted_success == 3.5
    assert objective(out) == pytest.approx(1.85, rel=1e-15)
    assert objective(out, w_success=2.0, w_time=0.1) == pytest.approx(3.7, rel=1e-15)


def test_reward_weights_defaults():
    """omega_1 = 1 per completed task, omega_2 = 0.05 per second of makespan, omega_3 = 2 per decision with
    a disconnected retained graph (docs/design.md#learning)."""
    assert DEFAULT_WEIGHTS.as_tuple() == (1.0, 0.05, 2.0)


@pytest.mark.parametrize(
    ("n", "edges", "lam2"),
    [
        (2, [(0, 1)], 2.0),  # one link: eigenvalues 0, 2
        (2, [], 0.0),  # two UAVs, no link: disconnected
        (3, [(0, 1), (1, 2)], 1.0),  # path P3: Laplacian eigenvalues 0, 1, 3
        (3, [(0, 1), (1, 2), (0, 2)], 3.0),  # complete K3: 0, 3, 3
        (4, [(0, 1), (1, 2), (2, 3), (3, 0)], 2.0),  # cycle C4: 0, 2, 2, 4
        (4, [(0, 1), (2, 3)], 0.0),  # two components: 0 twice
        (3, [(0, 1)], 0.0),  # an isolated UAV
        (1, [], 0.0),  # one UAV: 0.0 by definition (and connected)
    ],
)
def test_algebraic_connectivity_hand_worked(n, edges, lam2):
    """Eq. eqConnectivityPenalty: ``lambda_2`` of the Laplacian of the retained graph; connected iff
    ``lambda_2 > LAMBDA2_TOL`` (always for a single UAV)."""
    assert algebraic_connectivity(n, edges) == pytest.approx(lam2, abs=1e-12)
    assert is_connected(n, edges) is (lam2 > LAMBDA2_TOL or n < 2)


# ---------------------------------------------------------------- generator: defaults and draws


def test_generator_defaults_are_the_papers_table():
    """docs/design.md#scenario: paper Table 1 ranges (area 100 m x 100 m, v_max 7-14 m/s, f 6-14 GHz, B_max
    18-42 MHz,
    P_max 0.65-1.65 W, L 5-16 Mbit, c 3-10, deadline 24-58 s, rho_sen 8, R_min 0.10, N0 0.018) and the
    project's defaults (radius 2-6 m, kappa 1, a_max 4, weight 1, beta0 1e4, alpha 2, d_LOS 150 m,
    range 60 m, 2 nearest neighbours)."""
    assert ScenarioConfig() == ScenarioConfig(
        area=(100.0, 100.0),
        v_max=(7.0, 14.0),
        cpu_freq=(6.0, 14.0),
        b_max=(18.0, 42.0),
        p_max=(0.65, 1.65),
        data=(5.0, 16.0),
        cycles_per_bit=(3.0, 10.0),
        deadline=(24.0, 58.0),
        radius=(2.0, 6.0),
        kappa=(1.0, 1.0),
        sense_rate=8.0,
        a_max=4.0,
        weight=1.0,
        N0=0.018,
        R_min=0.10,
        beta0=1e4,
        alpha=2.0,
        d_los=150.0,
        comm_range=60.0,
        k_nearest=2,
    )


def test_generated_fields_come_from_the_config():
    """Every field of a generated scenario is drawn from its configured range (degenerate ranges pin it):
    with v_max in [9, 9], f in [5, 5] ... each UAV and task carries exactly the configured value; UAVs start
    at rest inside the area; the parameters are the config's."""
    cfg = ScenarioConfig(
        area=(50.0, 20.0),
        v_max=(9.0, 9.0),
        cpu_freq=(5.0, 5.0),
        b_max=(30.0, 30.0),
        p_max=(1.5, 1.5),
        data=(7.0, 7.0),
        cycles_per_bit=(4.0, 4.0),
        deadline=(33.0, 33.0),
        radius=(3.0, 3.0),
        kappa=(2.0, 2.0),
        sense_rate=6.0,
        a_max=5.0,
        weight=0.5,
        N0=0.02,
        R_min=0.2,
    )
    sc = generate_scenario(np.random.default_rng(3), 4, 5, 0.6, cfg)
    assert sc.n_uavs == 4 and sc.n_tasks == 5 and len(sc.deps) == n_dag_edges(5, 0.6) == 6
    for u in sc.uavs:
        assert (u.v_max, u.cpu_freq, u.b_max, u.p_max, u.kappa, u.sense_rate, u.a_max) == (
            9.0, 5.0, 30.0, 1.5, 2.0, 6.0, 5.0,
        )  # fmt: skip
        assert u.vel == (0.0, 0.0) and 0 <= u.pos[0] <= 50 and 0 <= u.pos[1] <= 20
    for t in sc.tasks:
        assert (t.radius, t.data, t.cycles_per_bit, t.weight, t.deadline) == (3.0, 7.0, 4.0, 0.5, 33.0)
        assert 0 <= t.center[0] <= 50 and 0 <= t.center[1] <= 20
    assert (sc.params.N0, sc.params.R_min) == (0.02, 0.2)
    xs = [u.pos[0] for u in sc.uavs] + [t.center[0] for t in sc.tasks]
    assert max(xs) > 20  # x is drawn over the 50 m side, not the 20 m one


@pytest.mark.parametrize(("field", "value"), [("n_uavs", 0), ("n_tasks", 0)])
def test_generator_rejects_empty_instances(field, value):
    kwargs = {"n_uavs": 3, "n_tasks": 2, field: value}
    with pytest.raises(ValueError, match=f"^{field}: must be >= 1, got 0"):
        generate_scenario(np.random.default_rng(0), **kwargs)


# ---------------------------------------------------------------- generator: the task DAG


@pytest.mark.parametrize(
    ("n_tasks", "complexity", "edges"),
    [
        (10, 0.7, 32),  # 45 pairs: 0.7 * 45 = 31.5 (31.499999999999996 in floats) rounds up to 32
        (6, 0.3, 5),  # 15 pairs: 4.5 (exact in floats) -> 5
        (10, 0.3, 14),  # 45 pairs: 13.5 (exact) -> 14
        (10, 0.69, 31),  # 31.05 -> 31: the guard moves only float halves
    ],
)
def test_dag_edge_count_rounds_float_halves_up(n_tasks, complexity, edges):
    """Eq. eqTaskComplexity inverted: ``round(C M (M - 1) / 2)``, halves up. ``C * P`` is often a half that
    floats store just below it (0.7 * 45 = 31.499999999999996); those must round up too."""
    assert n_dag_edges(n_tasks, complexity) == edges


# ---------------------------------------------------------------- generator: candidate links


def _pos(*xs: float) -> np.ndarray:
    return np.array([[x, 0.0] for x in xs])


def test_candidate_links_k_nearest_rule():
    """Candidate links: every pair within ``comm_range``, plus each UAV's ``k_nearest`` nearest neighbours
    (then repairs while disconnected). Four UAVs on a line at x = 0, 100, 300, 700 m, all gaps > 60 m:
    - k = 2: 0 -> {1 (100), 2 (300)}, 1 -> {0, 2 (200)}, 2 -> {1, 0}, 3 -> {2 (400), 1 (600)}:
      (0, 1), (0, 2), (1, 2), (1, 3), (2, 3);
    - k = 1: 0 -> 1, 1 -> 0, 2 -> 1, 3 -> 2: (0, 1), (1, 2), (2, 3) (connected, no repair);
    - k = 0: no link; the repairs add the shortest link between two components: (0, 1) (100 m), then
      (1, 2) (200 m), then (2, 3) (400 m);
    - k = 0, comm_range 250: (0, 1), (1, 2) within range; repair (2, 3)."""
    pos = _pos(0, 100, 300, 700)
    assert candidate_pairs(pos, 60.0, 2) == [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)]
    assert candidate_pairs(pos, 60.0, 1) == [(0, 1), (1, 2), (2, 3)]
    assert candidate_pairs(pos, 60.0, 0) == [(0, 1), (1, 2), (2, 3)]
    assert candidate_pairs(pos, 250.0, 0) == [(0, 1), (1, 2), (2, 3)]
    assert candidate_pairs(pos, 350.0, 0) == [(0, 1), (0, 2), (1, 2), (2, 3)]  # 0-2 is 300 m: in range
    assert candidate_pairs(pos, 60.0, 5) == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]  # k > N - 1


def test_candidate_links_k_nearest_is_not_the_repair():
    """The k-nearest links are added even where the graph is connected without them. UAVs at x = 0, 10,
    20, 1000: within 60 m (0, 1), (0, 2), (1, 2); k = 1 adds 3 -> 2 (980 m). k = 2 also adds 3 -> 1 (990 m),
    which no repair would (the graph is already connected); ties are broken by the lower index (UAV 1 is
    10 m from both 0 and 2)."""
    pos = _pos(0, 10, 20, 1000)
    assert candidate_pairs(pos, 60.0, 1) == [(0, 1), (0, 2), (1, 2), (2, 3)]
    assert candidate_pairs(pos, 60.0, 2) == [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)]
    assert candidate_pairs(pos, 5.0, 1) == [(0, 1), (1, 2), (2, 3)]  # 1's nearest: 0 (tie with 2)


def test_candidate_links_single_uav():
    assert candidate_pairs(_pos(0), 60.0, 2) == []


# ---------------------------------------------------------------- channel


def test_full_band_rates_hand_worked():
    """``R1_ij = B_i log2(1 + P_i g_bar_ij / (N0 B_i))`` (eq. eqScaCommRate at the whole band and power of
    transmitter i); diagonal 0. N0 = 0.05; B = (20, 10) MHz, P = (1, 2) W:
    - 0 -> 1, g = 3: SNR 1 * 3 / (0.05 * 20) = 3 -> 20 log2 4 = 40 Mbit/s;
    - 1 -> 0, g = 1.75: SNR 2 * 1.75 / (0.05 * 10) = 7 -> 10 log2 8 = 30 Mbit/s;
    - g = 0 (no link): 0. The matrix is not symmetric (each row is its transmitter's)."""
    g = np.array([[5.0, 3.0, 0.0], [1.75, 5.0, 0.0], [0.0, 0.0, 5.0]])
    r = full_band_rates(np.array([20.0, 10.0, 30.0]), np.array([1.0, 2.0, 1.0]), g, 0.05)
    np.testing.assert_allclose(r, [[0.0, 40.0, 0.0], [30.0, 0.0, 0.0], [0.0, 0.0, 0.0]], rtol=1e-14, atol=0)


def test_generator_draw_order_is_pinned():
    """A seed fixes the scenario because the draw order is fixed (module docstring): UAV x, UAV y (uniform in
    the area), then per UAV v_max, f, B_max, P_max, kappa; task centres x, y; per task radius, L, c, deadline;
    then the DAG (a permutation, then the edges). Replaying those draws on the same seed gives every field."""
    n, m = 4, 5
    sc = generate_scenario(np.random.default_rng(11), n, m, 0.5)
    rng = np.random.default_rng(11)
    cfg = ScenarioConfig()
    x, y = rng.uniform(0, 100.0, n), rng.uniform(0, 100.0, n)
    v_max, f, b, p, kap = (
        rng.uniform(*r, size=n) for r in (cfg.v_max, cfg.cpu_freq, cfg.b_max, cfg.p_max, cfg.kappa)
    )
    cx, cy = rng.uniform(0, 100.0, m), rng.uniform(0, 100.0, m)
    rad, data, cyc, dl = (
        rng.uniform(*r, size=m) for r in (cfg.radius, cfg.data, cfg.cycles_per_bit, cfg.deadline)
    )
    order = rng.permutation(m)
    for i, u in enumerate(sc.uavs):
        assert u.pos == (x[i], y[i]) and (u.v_max, u.cpu_freq, u.b_max, u.p_max, u.kappa) == (
            v_max[i], f[i], b[i], p[i], kap[i],
        )  # fmt: skip
    for k, t in enumerate(sc.tasks):
        assert t.center == (cx[k], cy[k]) and (t.radius, t.data, t.cycles_per_bit, t.deadline) == (
            rad[k], data[k], cyc[k], dl[k],
        )  # fmt: skip
    rank = {int(task): r for r, task in enumerate(order)}
    assert len(sc.deps) == n_dag_edges(m, 0.5) and all(rank[u] < rank[v] for u, v in sc.deps)


def test_generator_sizes_and_link_config():
    """Defaults N = 5 UAVs, M = 6 tasks (docs/design.md#scenario). The candidate links follow the config: with
    ``comm_range`` 1000 m every pair of the 100 m area is a link; with range 0 and ``k_nearest`` 0 only the
    repairs remain (a spanning tree: N - 1 links). The channel uses the config's ``alpha`` and ``d_LOS``:
    ``g = beta0 d^-alpha``, ``rho_LOS = exp(-d / d_LOS)``."""
    sc = generate_scenario(np.random.default_rng(5))
    assert (sc.n_uavs, sc.n_tasks) == (5, 6)
    full = generate_scenario(np.random.default_rng(5), 6, 2, 0.5, ScenarioConfig(comm_range=1000.0))
    assert len(full.links) == 15
    tree = generate_scenario(np.random.default_rng(5), 6, 2, 0.5, ScenarioConfig(comm_range=0.0, k_nearest=0))
    assert len(tree.links) == 5
    cfg = ScenarioConfig(alpha=3.0, d_los=50.0, beta0=2e4)
    sc = generate_scenario(np.random.default_rng(5), 4, 2, 0.5, cfg)
    for link in sc.links:
        d = float(np.hypot(*np.subtract(sc.uavs[link.i].pos, sc.uavs[link.j].pos)))
        assert link.gain == pytest.approx(2e4 * max(d, 1.0) ** -3.0, rel=1e-12)
        assert link.los == pytest.approx(np.exp(-d / 50.0), rel=1e-12)


def test_candidate_links_defaults_and_range_boundary():
    """Defaults: 60 m range, 2 nearest neighbours (docs/design.md#scenario); a pair exactly 60 m apart is in
    range.
    UAVs at (0, 0), (60, 0), (30, 10) with k = 0: all three pairs are within 60 m (the 60 m one included).
    UAVs A (0, 0), B (60.5, 0), C (10, 1), D (50.5, 1): every pair but A-B (60.5 m) is within 60 m, and
    neither A nor B has the other among its 2 nearest (C, D at 10 and 50.5 m), so A-B is no link; a 61 m
    range or k = 3 would add it."""
    tri = np.array([[0.0, 0.0], [60.0, 0.0], [30.0, 10.0]])
    assert candidate_pairs(tri, 60.0, 0) == [(0, 1), (0, 2), (1, 2)]
    quad = np.array([[0.0, 0.0], [60.5, 0.0], [10.0, 1.0], [50.5, 1.0]])
    assert candidate_pairs(quad) == [(0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    assert (
        candidate_pairs(quad, 61.0, 2) == candidate_pairs(quad, 60.0, 3) == [(0, 1), *candidate_pairs(quad)]
    )


def test_components_label_each_connected_part_in_order_of_its_first_uav():
    """_components: the connected parts of the UAV graph labelled 0, 1, 2, ... in order of their lowest
    index (candidate_pairs joins parts while the largest label is above 0). Worked: edges 0-3 and 2-4 on
    6 UAVs give parts {0, 3}, {1}, {2, 4}, {5}: labels [0, 1, 2, 0, 2, 3]."""
    from dualgraph.physics.generator import _components

    adj = np.zeros((6, 6), dtype=bool)
    for i, j in ((0, 3), (2, 4)):
        adj[i, j] = adj[j, i] = True
    assert _components(adj).tolist() == [0, 1, 2, 0, 2, 3]
    assert _components(np.ones((3, 3), dtype=bool)).tolist() == [0, 0, 0]
