# Training across sizes (docs/experiments.md "Training across sizes"): fine-tune a checkpoint on label
# shards of N = 5, 10, 20 (M 1..6, 5..25, 10..50) written by scripts/make_labels.py, one fitting round
# (the DAgger rounds are shard multiruns played by the previous output: policy=...). Nothing is collected
# in process; the predictor stage runs at env.n_uavs; no RL.
_target_: dualgraph.rl.stages.TrainConfig
imitation_episodes: 0        # no in-process episodes: the data are the shards
imitation_rounds: 0
imitation_val_episodes: 50   # held-out N = 5 episodes (exhaustive labels) beside the val shards
imitation_epochs: 20
imitation_dagger_epochs: null
imitation_jobs: 2
imitation_threads: 2
imitation_lr: 3.0e-4        # fine-tuning: below the from-scratch 1e-3
imitation_labels: local
imitation_data: [data/labels/sizes]
init_weights: checkpoints/default.pt
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 0
joint_updates: 0
checkpoint_every: 25
validate_seeds: 4
