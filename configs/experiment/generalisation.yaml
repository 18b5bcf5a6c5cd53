# @package _global_
# Beyond the paper: size generalisation. The proposed policy trained on N = 5 UAVs and M <= 6 tasks, tested
# on M up to 20 (N = 5) and N up to 10 (M = 6, and N = 10 with M = 20), against the baselines (no oracle:
# N^M assignments). Also gives decision time per method at the larger sizes.
defaults:
  - base
  - _self_

bench:
  name: generalisation
  n_eval_seeds: 10
  grids:
    - {n_uavs: [5], n_tasks: [6, 8, 10, 15, 20], complexity: [0.5]}
    - {n_uavs: [3, 7, 10], n_tasks: [6], complexity: [0.5]}
    - {n_uavs: [10], n_tasks: [20], complexity: [0.5]}

variants:
  heft: {label: HEFT, methods: [heft], seeds: [0]}
  greedy: {label: Greedy, methods: [greedy], seeds: [0]}
  nearest: {label: Nearest, methods: [nearest], seeds: [0]}
  resource: {label: Resource priority, methods: [resource], seeds: [0]}
  random: {label: Random, methods: [random], seeds: [0]}
  default: {label: Proposed, learned: true, recipe: default}
  proposed: {label: Proposed (paper recipe), learned: true}

hydra:
  sweeper:
    params:
      variant: default,heft,greedy,nearest,resource,random,proposed
      seed: 0,1,2
