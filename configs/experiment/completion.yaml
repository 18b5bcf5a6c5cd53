# @package _global_
# Fig. figCompletionPerformance: makespan and completed tasks vs the number of tasks M = 1..6 (C = 0.5) and
# vs the task-graph complexity C = 0.05..0.95 (M = 6), for every method: the learned ones (policies from
# outputs/models/, trained by reward_convergence if missing), the proposed policy without reconfiguration,
# and the baselines (the oracle for M <= 6). Also gives decision time per method and the gap to the oracle.
defaults:
  - base
  - _self_

bench:
  name: completion
  n_eval_seeds: 20
  grids:
    - {n_uavs: [5], n_tasks: [1, 2, 3, 4, 5, 6], complexity: [0.5]}
    - {n_uavs: [5], n_tasks: [6], complexity: [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95]}

variants:
  # the oracles (N^M assignments per decision, ~4 s per M = 6 episode) run as 3 jobs on thirds of the test seeds.
  # "Oracle" is the reference: make_method("oracle"), every assignment under all candidate links and the aware
  # split; "Oracle (Greedy rule)" (oracle_greedy: scored links, mean split) is the earlier reference.
  strong_oracle: {label: Oracle, methods: [oracle], max_tasks: 6, seeds: [0, 1, 2], shard: true}
  oracle: {label: Oracle (Greedy rule), methods: [oracle_greedy], max_tasks: 6, seeds: [0, 1, 2], shard: true}
  heft: {label: HEFT, methods: [heft], seeds: [0]}
  greedy: {label: Greedy, methods: [greedy], seeds: [0]}
  nearest: {label: Nearest, methods: [nearest], seeds: [0]}
  resource: {label: Resource priority, methods: [resource], seeds: [0]}
  random: {label: Random, methods: [random], seeds: [0]}
  # the learned policy of the default recipe (scripts/train.py's default) and of the paper's recipe; the ablations
  # below are the paper recipe's
  default: {label: Proposed, learned: true, recipe: default}
  proposed: {label: Proposed (paper recipe), learned: true}
  no_reconf: {label: No reconfiguration, learned: true, reconfigure: false}
  no_split: {label: No Split, learned: true, overrides: {split: none}}
  mean_split: {label: Mean Split, learned: true, overrides: {split: mean}}
  gnn: {label: GNN PPO, learned: true, overrides: {model: {encoder: gnn}}}
  mlp: {label: MLP PPO, learned: true, overrides: {model: {encoder: mlp}}}

hydra:
  sweeper:
    params:
      variant: default,strong_oracle,oracle,heft,greedy,nearest,resource,random,proposed,no_reconf,no_split,mean_split,gnn,mlp
      seed: 0,1,2
