# @package _global_
# Fig. figPredictionAccuracyComplexity: completion-time prediction accuracy (1 - mean relative error of the
# predicted T_total against the makespan of the executed decision, at every decision epoch of the test
# scenarios) vs task-graph complexity, for the Proposed, GNN and MLP predictors (M = 6).
defaults:
  - base
  - _self_

bench:
  name: prediction_accuracy
  n_eval_seeds: 20
  prediction: true
  grids:
    - {n_uavs: [5], n_tasks: [6], complexity: [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95]}

variants:
  default: {label: Proposed, learned: true, recipe: default}
  proposed: {label: Proposed (paper recipe), learned: true}
  gnn: {label: GNN, learned: true, overrides: {model: {encoder: gnn}}}
  mlp: {label: MLP, learned: true, overrides: {model: {encoder: mlp}}}

hydra:
  sweeper:
    params:
      variant: default,proposed,gnn,mlp
      seed: 0,1,2
