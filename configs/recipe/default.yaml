# @package _global_
# The default recipe (beyond the paper; README "Learning"): the paper's networks with HEFT-style pair
# features and a split head that starts from the aware rule, warm-started by imitation of the strong oracle
# (DAgger, soft labels), then the predictor stage and (train=short only) joint PPO with a shared baseline,
# log-probs on the acting rows only, and model selection that also scores the imitation weights.
# `recipe=paper` restores the paper's recipe.
recipe_name: default
model:
  features: heft          # pair features: sensing, local / aware compute and finish estimates
  split_prior: aware      # phi_X corrects the logits log(1/tau_j) of the aware split (zero at start)
  concentration: 100.0    # Dirichlet concentration at start (samples near the mean)
  split_entropy: false    # no differential entropy of X in the bonus
algo:
  baseline: shared        # advantage = R - mean R of the same scenario's group (POMO)
  group_size: 4
  n_envs: 64              # 16 scenarios x 4 rollouts per update
  minibatches: 2
  lr: 1.0e-4
  ent_coef: 0.0
train:                    # the budget is the train group's (train=default | long | quick)
  assign_split: learn       # stage 2 (if any) trains Y under the policy's own X
  pretrain_encoder: false   # stage 1 fits the predictor only (keeps the imitation encoder)
  select_initial: true      # stage-3 model selection also scores the imitation weights
