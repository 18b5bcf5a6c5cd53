# Random (uniform Y, random connected topology, Dirichlet(1) split).
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES); further keys go to the class's
# constructor (e.g. rates: estimate). Select it with +baseline=random.
_target_: dualgraph.baselines.make_method
name: random
