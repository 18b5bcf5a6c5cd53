# Main config of scripts/train.py (and of scripts/benchmark.py, whose experiment=NAME picks one of
# experiment/*). train.py's groups: env, model, algo, train, recipe, and baseline/* (one per
# dualgraph.baselines name, not in the defaults): +baseline=NAME adds that baseline to the final evaluation.
# A group of the other script is an error naming it (dualgraph.experiments.config_groups); --help lists
# only the script's own groups.
# recipe=default (the improved recipe) changes some model / algo / train settings of the groups; recipe=paper
# keeps the groups' settings, which are the paper's recipe.
defaults:
  - env: default
  - model: attention
  - algo: ppo
  - train: default
  - recipe: default
  - _self_
  - experiment: null
  - override hydra/help: groups  # --help lists the script's own groups (configs/hydra/help/groups.yaml)

seed: 0
# split rule of the final policy (stage 3 and evaluation): learn | mean (Mean Split) | none (No Split)
split: learn
# topology rule of the final policy: learn | all (every candidate link)
topology: learn
resume: null          # path to a checkpoint.pt to continue from
save_to: null         # also copy the final checkpoint (+ config and evaluation table) here
progress: true
device: auto          # auto | cpu | cuda: networks for training and evaluation (auto: CUDA if available)
torch_threads: 1     # tiny tensors: one thread is fastest and robust to a busy machine

# The final evaluation grid: N = env.n_uavs, M = eval.n_tasks x C = eval.complexity. It does NOT follow an
# env.n_tasks / env.complexity override (so runs stay comparable on the same test cells); train.py logs the
# grid and warns when it does not cover the training range: set eval.n_tasks=[...] to move it.
eval:
  n_seeds: 20         # test seeds per (n_tasks, complexity) cell, from dualgraph.evaluation.eval_seeds
  n_tasks: [2, 4, 6]
  complexity: [0.25, 0.75]
  mode: greedy        # policy mode at evaluation: greedy | sample
  k: 1                # best-of-K candidates (1: the greedy decision alone; see scripts/evaluate.py)
  baselines: [greedy]

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  callbacks:  # -m sweeps: one line per finished job with the count and the ETA
    sweep_progress:
      _target_: dualgraph.experiments.sweep_progress.SweepProgress
  sweep:  # -m sweeps land under outputs/ too: `tensorboard --logdir outputs` sees every run
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
save_name: default  # file name (without .pt) under save_to
overwrite: false    # save_to: replace existing <save_name>.* files (checkpoints/ holds the shipped ones)
