# Resource priority.
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES); further keys go to the class's
# constructor (e.g. rates: estimate). Select it with +baseline=resource.
_target_: dualgraph.baselines.make_method
name: resource
