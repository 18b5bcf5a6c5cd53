env:
  _target_: dualgraph.env.EnvConfig
  n_uavs: 5
  n_tasks:
  - 1
  - 6
  complexity:
  - 0.05
  - 0.95
  reconfigure: true
  allocator: kkt
  omega1: 1.0
  omega2: 0.05
  omega3: 2.0
model:
  _target_: dualgraph.nn.policy.PolicyConfig
  hidden: 64
  rounds: 5
  layers: 2
  heads: 4
  encoder: attention
  concentration: 100.0
  topology_bias: 0.0
  features: heft
  split_prior: aware
  split_entropy: false
algo:
  _target_: dualgraph.rl.ppo.PPOConfig
  n_envs: 64
  n_steps: 8
  lr: 0.0001
  adam_eps: 1.0e-05
  anneal_lr: false
  gamma: 1.0
  gae_lambda: 1.0
  epochs: 4
  minibatches: 2
  clip_coef: 0.2
  clip_vloss: true
  norm_adv: true
  ent_coef: 0.0
  vf_coef: 0.5
  pred_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.05
  k_candidates: 1
  baseline: shared
  group_size: 4
train:
  _target_: dualgraph.rl.stages.TrainConfig
  imitation_episodes: 0
  imitation_rounds: 0
  imitation_val_episodes: 50
  imitation_epochs: 8
  imitation_dagger_epochs: null
  imitation_jobs: 2
  imitation_threads: 2
  imitation_lr: 0.0001
  imitation_labels: local
  imitation_data:
  - data/labels/sizes
  init_weights: outputs/sizes/round2.pt
  pretrain_rollouts: 8
  pretrain_epochs: 20
  pretrain_lr: 0.001
  assign_updates: 0
  joint_updates: 0
  checkpoint_every: 25
  validate_seeds: 4
  assign_split: learn
  pretrain_encoder: false
  select_initial: true
recipe_name: default
seed: 0
split: learn
topology: learn
resume: null
save_to: checkpoints
progress: false
device: auto
torch_threads: 1
eval:
  n_seeds: 20
  n_tasks:
  - 2
  - 4
  - 6
  complexity:
  - 0.25
  - 0.75
  mode: greedy
  k: 1
  baselines:
  - greedy
save_name: sizes
overwrite: false
