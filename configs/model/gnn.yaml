# GNN PPO ablation: equal-weight aggregation instead of attention.
defaults:
  - attention
  - _self_
encoder: gnn
