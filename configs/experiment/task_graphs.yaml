# @package _global_
# Fig. figTaskGraphExamples: task DAGs drawn by the generator (dualgraph.physics.generator.random_dag) at complexity
# 0.05..0.75, plus edge count / depth / source fraction over many draws per complexity. No training.
defaults:
  - base
  - _self_

variant: examples
bench:
  name: task_graphs
  kind: task_graphs
  task_graphs:
    n_tasks: 6
    complexity: [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75]
    stats_n_tasks: [4, 6, 10]
    stats_complexity: [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95]
    n_draws: 200

variants:
  examples: {label: Generator, methods: [], learned: false, seeds: [0]}

hydra:
  sweeper:
    params:
      variant: examples
      seed: 0
