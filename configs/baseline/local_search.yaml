# HEFT's assignment improved by local search (single-task moves, each simulated to the end) under the
# reference oracle's rule (every candidate link, aware split); beyond the paper, a stronger baseline.
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES). Select it with +baseline=local_search.
_target_: dualgraph.baselines.make_method
name: local_search
