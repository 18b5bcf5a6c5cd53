# A smoke-test budget (24 s on 2 cores, measured, with the default eval grid): tiny stages, used by the tests.
_target_: dualgraph.rl.stages.TrainConfig
pretrain_rollouts: 1
pretrain_epochs: 2
pretrain_lr: 1.0e-3
assign_updates: 2
joint_updates: 2
checkpoint_every: 2
imitation_episodes: 0     # the default recipe's stage 0 (a smoke test sets e.g. 20)
imitation_rounds: 1
imitation_val_episodes: 10
imitation_epochs: 3
imitation_jobs: 1
imitation_labels: exhaustive  # "exhaustive" | "local" (local search for > 4 pending tasks; scripts/bench_labels.py)
