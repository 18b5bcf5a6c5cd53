# @package _global_
# The paper's recipe (Sec. IV-A-1) exactly as it was trained before the default changed: the groups'
# defaults (model/attention, algo/ppo) unchanged and the train/paper budget. PPO with a critic (GAE, gamma = lambda = 1),
# stage 1 predictor pretraining, stage 2 assignment RL under the mean split, stage 3 joint RL with a
# Dirichlet split learned from scratch (its differential entropy in the bonus), best-of-K by the predictor.
defaults:
  - override /train: paper

recipe_name: paper
