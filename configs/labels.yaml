# Config of scripts/make_labels.py: one shard of imitation labels (dualgraph.rl.dataset.ShardSpec) per job.
# A dataset across sizes is a -m multirun over sizes and shard indices on a launcher, e.g.
#   python scripts/make_labels.py -m hydra/launcher=joblib size=n5,n10,n20 shard=0,1,2,3
# (docs/experiments.md "Training across sizes"); re-running fills in only the missing shards.
defaults:
  - size: n5
  - _self_
  - override hydra/help: groups  # --help lists the script's own groups

shard: 0              # index in the seeded stream of (seed, split, size): shards never share a scenario
seed: 0               # dataset seed
split: train          # train | val (disjoint seed ranges)
policy: null          # null: the labeller plays (expert round); a checkpoint: it plays, sampled (DAgger)
jobs: 1               # worker processes inside one job (the launcher runs jobs in parallel)
out: data/labels/sizes
overwrite: false      # replace a shard of another spec (a shard of the same spec is always kept)
progress: true
reconfigure: true
allocator: kkt
omega1: 1.0
omega2: 0.05

hydra:
  run:
    dir: outputs/labels/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: outputs/multirun/labels/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    sweep_progress:
      _target_: dualgraph.experiments.sweep_progress.SweepProgress
  job:
    chdir: false
