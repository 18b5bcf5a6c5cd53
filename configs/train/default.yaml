# The default recipe's budget (<= 15 min on a 2-core machine: 765 s measured; docs/results.md): imitation of
# the strong oracle with local-search labels, an expert round and 4 DAgger rounds of 3,000 episodes (the long
# budget's data), the expert round fitted 20 epochs and each DAgger round 4 from the previous round's
# weights, fitting on 2 threads; predictor pretraining; no RL (PPO after imitation was worse in both runs
# that kept its weights). 30 / 6 epochs: 1,012 s and a better policy (docs/results.md, the main table).
_target_: dualgraph.rl.stages.TrainConfig
imitation_episodes: 3000     # per round (oracle-labelled episodes, N = 5, M = 1..6)
imitation_rounds: 4          # DAgger rounds after the expert round
imitation_val_episodes: 150  # held-out episodes for the imitation model selection
imitation_epochs: 20         # fitting epochs of the expert round
imitation_dagger_epochs: 4   # fitting epochs of each DAgger round (null: imitation_epochs)
imitation_jobs: 2            # worker processes for the oracle labels
imitation_threads: 2         # torch threads while fitting (null: torch_threads)
imitation_lr: 1.0e-3         # AdamW learning rate of the imitation fits
imitation_labels: local      # local search above 4 pending tasks (README "Learning"); exhaustive: the earlier labels
imitation_data: []           # label shards on disk fitted beside the collected states (train=sizes)
init_weights: null           # start from a checkpoint's weights
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 0            # stage 2 is replaced by imitation
joint_updates: 0
checkpoint_every: 25
validate_seeds: 4            # model selection in stage 3 (greedy policy, 4 x 6 validation episodes)
