# @package _global_
# Shared settings of the benchmark experiments (scripts/benchmark.py); every experiment file starts from it
# (`defaults: [base, _self_]`) and holds only its changes. Not an experiment by itself.
#
# A job is one (variant, seed): `python scripts/benchmark.py -m experiment=NAME` sweeps the experiment's
# `hydra.sweeper.params` (variant x seed); `variant=a,b seed=0` on the command line narrows the sweep.
defaults:
  - override /recipe: paper  # the sweeps' policies are the paper recipe's (results/ were made with it)

results_dir: results        # results/<bench.name>/<variant>-s<seed>/: CSV + metadata.json (to commit)
models_dir: outputs/models  # trained policies shared by all experiments (checkpoints; git-ignored)
force: false           # re-run a finished job (one with metadata.json)
aggregate: false       # merge the finished jobs into results/<bench.name>/summary.csv etc. instead of a job
variant: proposed
progress: false

bench:
  name: ???            # the experiment, and its directory under results_dir
  kind: evaluate       # evaluate | task_graphs
  # Training budget of every learned variant, applied on top of the recipe's own budget (train=paper here,
  # which keeps its stage-3 model selection on validation seeds at every checkpoint); choosing another train
  # config on the command line (e.g. `train=quick`) uses that config as is. Sized for the ~2 h full run on
  # 2 cores: 30 policies, ~5.5 min each on one core (sizing in docs/results_section.md).
  train:
    pretrain_rollouts: 8
    pretrain_epochs: 20
    assign_updates: 150
    joint_updates: 350
    checkpoint_every: 25
  # Budget (configs/train/<name>.yaml) of the variants with their own recipe (Variant.recipe, e.g.
  # `recipe: default` for the default recipe's "Proposed"); bench.train above does not apply to them.
  recipe_train:
    default: short    # the budget the committed experiment results were trained with (configs/train/short.yaml)
  n_eval_seeds: 20     # test seeds per cell (dualgraph.evaluation.eval_seeds: disjoint from training seeds)
  grids:               # each grid is one evaluate() call over the product of its lists
    - {n_uavs: [5], n_tasks: [2, 4, 6], complexity: [0.25, 0.75]}
  reconfigure: null    # evaluation reconfigure (null: env.reconfigure); a variant may override it
  prediction: false    # also measure the predictor's accuracy (learned variants) on the grids
  mode: ${eval.mode}   # policy at evaluation (as scripts/train.py): greedy | sample
  k: ${eval.k}         # best-of-K candidates (the paper: mode=sample, k=4, selector=predictor)
  selector: predictor  # predictor (eq. eqPredictionSelection) | simulator (dualgraph.nn.method.PolicyMethod)

# Each experiment defines `variants: {name: {...}}` with the fields of dualgraph.experiments.Variant: label,
# learned (train or load a policy), overrides (nested config changes of that policy: they enter its model
# key), recipe (null: this experiment's, the paper's; default: the default recipe at bench.recipe_train's
# budget), methods (baseline names), reconfigure, max_tasks, seeds (the training seeds it runs for; null: all),
# tags (figure panels).
variants: {}

hydra:
  run:
    dir: outputs/benchmark/${bench.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/benchmark/${bench.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${variant}-s${seed}
  job:
    chdir: false
