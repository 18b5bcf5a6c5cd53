# A longer budget of the default recipe (<= 60 min on 2 cores: 2,937 s measured): more imitation data and
# DAgger rounds, local-search labels. checkpoints/default.pt is its output (seed 0).
_target_: dualgraph.rl.stages.TrainConfig
imitation_episodes: 3000
imitation_rounds: 4
imitation_val_episodes: 150
imitation_epochs: 30
imitation_jobs: 2
imitation_dagger_epochs: null   # every round fits imitation_epochs
imitation_threads: null
imitation_lr: 1.0e-3
imitation_labels: local      # local search above 4 pending tasks; exhaustive: the earlier labels (2,000 x 3 rounds then)
imitation_data: []
init_weights: null
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 0
joint_updates: 0              # no RL after imitation: in both runs where PPO weights were kept they were worse
checkpoint_every: 25
validate_seeds: 4
