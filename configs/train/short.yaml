# The default recipe's earlier budget (before the DAgger rounds were re-sized to the cheaper labels): an
# expert round + 2 DAgger rounds of 1,500 episodes, 60 PPO updates (664 s measured). The experiments' default-recipe
# variants (bench.recipe_train in configs/experiment/base.yaml) keep it, so their committed results stay reproducible.
_target_: dualgraph.rl.stages.TrainConfig
imitation_episodes: 1500     # per round (oracle-labelled episodes, N = 5, M = 1..6)
imitation_rounds: 2          # DAgger rounds after the expert round
imitation_val_episodes: 100  # held-out episodes for the imitation model selection
imitation_epochs: 30
imitation_jobs: 2            # worker processes for the oracle labels
imitation_labels: local     # local search above 4 pending tasks (README "Learning"); exhaustive: the earlier labels
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 0            # stage 2 is replaced by imitation
joint_updates: 60
checkpoint_every: 25
validate_seeds: 4            # model selection in stage 3 (greedy policy, 4 x 6 validation episodes)
