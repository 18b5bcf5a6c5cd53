# The reference oracle: every Y under all candidate links and the aware split.
# Built by name with dualgraph.baselines.make_method (METHOD_NAMES); further keys go to the class's
# constructor (e.g. rates: estimate). Select it with +baseline=oracle.
_target_: dualgraph.baselines.make_method
name: oracle
