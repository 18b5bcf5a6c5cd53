# @package _global_
# N = 10, M 5..25: local-search labels (refine 0: the final sweep fills every row), the first 6 epochs.
n_uavs: 10
n_tasks: [5, 25]
complexity: [0.05, 0.95]
episodes: 60
labels: local
exhaustive_upto: 4
refine: 0
max_states: 6
