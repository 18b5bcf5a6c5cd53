# Default budget: all three stages in <= 15 min on a 2-core machine.
_target_: dualgraph.rl.stages.TrainConfig
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 200
joint_updates: 700
checkpoint_every: 20
