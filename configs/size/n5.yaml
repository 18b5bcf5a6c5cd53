# @package _global_
# The paper's size: N = 5, M 1..6, exhaustive labels up to 4 pending tasks, local search (refine 1) above.
n_uavs: 5
n_tasks: [1, 6]
complexity: [0.05, 0.95]
episodes: 400         # per shard (about 3.5 labelled states each)
labels: local
exhaustive_upto: 4
refine: 1
max_states: 0         # every decision epoch
