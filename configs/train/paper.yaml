# The paper recipe's budget (recipe=paper): its three stages in <= 15 min on a 2-core machine.
_target_: dualgraph.rl.stages.TrainConfig
pretrain_rollouts: 8
pretrain_epochs: 20
pretrain_lr: 1.0e-3
assign_updates: 200
joint_updates: 600
checkpoint_every: 30
validate_seeds: 4     # model selection in stage 3: greedy policy on 4 x 6 validation episodes per checkpoint
