# @package _global_
# Fig. figRewardConvergence: episode reward during training. (a) R = 1..6 message-passing rounds of the
# proposed encoder; (b) Proposed vs No Split (split=none), Mean Split (split=mean), GNN PPO (model=gnn),
# MLP PPO (model=mlp). Trains every policy the other experiments reuse (outputs/models/).
defaults:
  - base
  - _self_

bench:
  name: reward_convergence
  n_eval_seeds: 10

variants:
  proposed: {label: Proposed (paper recipe), learned: true, tags: [rounds, baselines]}
  r1: {label: "R = 1", learned: true, overrides: {model: {rounds: 1}}, tags: [rounds]}
  r2: {label: "R = 2", learned: true, overrides: {model: {rounds: 2}}, tags: [rounds]}
  r3: {label: "R = 3", learned: true, overrides: {model: {rounds: 3}}, tags: [rounds]}
  r4: {label: "R = 4", learned: true, overrides: {model: {rounds: 4}}, tags: [rounds]}
  r6: {label: "R = 6", learned: true, overrides: {model: {rounds: 6}}, tags: [rounds]}
  no_split: {label: No Split, learned: true, overrides: {split: none}, tags: [baselines]}
  mean_split: {label: Mean Split, learned: true, overrides: {split: mean}, tags: [baselines]}
  gnn: {label: GNN PPO, learned: true, overrides: {model: {encoder: gnn}}, tags: [baselines]}
  mlp: {label: MLP PPO, learned: true, overrides: {model: {encoder: mlp}}, tags: [baselines]}

hydra:
  sweeper:
    params:
      variant: proposed,r1,r2,r3,r4,r6,no_split,mean_split,gnn,mlp
      seed: 0,1,2
