# Env constructor arguments (dualgraph.env.UAVTaskAllocationEnv); scenarios drawn per reset. The scripts pass
# instantiate(cfg.env).to_kwargs(), a plain dict of these keys, to the env.
_target_: dualgraph.env.EnvConfig
n_uavs: 5
n_tasks: [1, 6]
complexity: [0.05, 0.95]
reconfigure: true
allocator: kkt
omega1: 1.0
omega2: 0.05
omega3: 2.0
