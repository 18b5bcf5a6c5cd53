# Greedy (the paper's): scored topology, mean split.
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES); further keys go to the class's
# constructor (e.g. rates: estimate). Select it with +baseline=greedy.
_target_: dualgraph.baselines.make_method
name: greedy
