# HEFT-style list scheduling, scored topology.
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES); further keys go to the class's
# constructor (e.g. rates: estimate). Select it with +baseline=heft.
_target_: dualgraph.baselines.make_method
name: heft
