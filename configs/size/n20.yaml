# @package _global_
# N = 20, M 10..50: local-search labels (refine 0), the first 3 epochs (about 1 s of simulation each).
n_uavs: 20
n_tasks: [10, 50]
complexity: [0.05, 0.95]
episodes: 40
labels: local
exhaustive_upto: 4
refine: 0
max_states: 3
