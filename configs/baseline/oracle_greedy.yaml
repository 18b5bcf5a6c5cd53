# The oracle under Greedy's rule (scored topology, mean split).
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES); further keys go to the class's
# constructor (e.g. rates: estimate). Select it with +baseline=oracle_greedy.
_target_: dualgraph.baselines.make_method
name: oracle_greedy
