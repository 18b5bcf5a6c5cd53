# @package _global_
# Fig. figMessagePassingRounds: makespan, completed tasks and prediction accuracy vs the number of message
# passing rounds R = 1..6 (R = 5 is the proposed policy), M = 6 at low to high complexity.
defaults:
  - base
  - _self_

bench:
  name: rounds
  n_eval_seeds: 20
  prediction: true
  grids:
    - {n_uavs: [5], n_tasks: [6], complexity: [0.05, 0.35, 0.65, 0.95]}

variants:
  r1: {label: "R = 1", learned: true, overrides: {model: {rounds: 1}}, tags: [rounds]}
  r2: {label: "R = 2", learned: true, overrides: {model: {rounds: 2}}, tags: [rounds]}
  r3: {label: "R = 3", learned: true, overrides: {model: {rounds: 3}}, tags: [rounds]}
  r4: {label: "R = 4", learned: true, overrides: {model: {rounds: 4}}, tags: [rounds]}
  proposed: {label: "R = 5", learned: true, tags: [rounds]}
  r6: {label: "R = 6", learned: true, overrides: {model: {rounds: 6}}, tags: [rounds]}
  # the default recipe's policy at R = 1, 3 and 5 (training seed 0 only: its imitation labels cost ~18 min per
  # policy on 2 cores)
  d_r1: {label: "Proposed, R = 1", learned: true, recipe: default, overrides: {model: {rounds: 1}}, seeds: [0], tags: [rounds_default]}
  d_r3: {label: "Proposed, R = 3", learned: true, recipe: default, overrides: {model: {rounds: 3}}, seeds: [0], tags: [rounds_default]}
  default: {label: "Proposed, R = 5", learned: true, recipe: default, seeds: [0], tags: [rounds_default]}

hydra:
  sweeper:
    params:
      variant: r1,r2,r3,r4,proposed,r6,d_r1,d_r3,default
      seed: 0,1,2
