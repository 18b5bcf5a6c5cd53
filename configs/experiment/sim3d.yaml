# @package _global_
# Fig. Sim2Real_Res in the 3-D simulation: makespan vs task-graph complexity for Proposed (checkpoint),
# HEFT and Greedy flown in pybullet, and the simulated-vs-timeline makespan gap per method. Run by
# `python scripts/sim3d.py mode=experiment` (it reads bench.sim3d here; no training), which writes
# results/sim3d/ and figures/sim3d_makespan.png. scripts/benchmark.py does not run it (no methods for its
# evaluation: the variant below only names the experiment).
defaults:
  - base
  - _self_

variant: sim3d
bench:
  name: sim3d
  kind: sim3d
  sim3d:                    # dualgraph.app.sim3d.experiment.Sweep
    n_uavs: 5
    n_tasks: 6
    complexity: [0.0, 0.25, 0.5, 0.75, 1.0]
    n_seeds: 5
    seed0: 1000
    methods: [proposed, heft, greedy]
    checkpoint: checkpoints/default.pt
    frame_size: 0.5
    plan: rollout           # the policy's decision (PolicyMethod plan): epoch | rollout, as one-shot `solve`

variants:
  sim3d: {label: 3-D simulation, methods: [], learned: false, seeds: [0]}

hydra:
  sweeper:
    params:
      variant: sim3d
      seed: 0
