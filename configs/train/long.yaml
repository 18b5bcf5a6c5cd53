# A longer budget of the default recipe (<= 60 min on 2 cores): more imitation data and DAgger rounds.
_target_: dualgraph.rl.stages.TrainConfig
imitation_episodes: 2000
imitation_rounds: 3
imitation_val_episodes: 150
imitation_epochs: 30
imitation_jobs: 2
imitation_labels: exhaustive  # "exhaustive" | "local" (local search for > 4 pending tasks; scripts/bench_labels.py)
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 0
joint_updates: 0              # no RL after imitation: in both runs where PPO weights were kept they were worse
checkpoint_every: 25
validate_seeds: 4
