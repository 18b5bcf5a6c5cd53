# MLP PPO ablation: no message passing, node MLPs only.
defaults:
  - attention
  - _self_
encoder: mlp
