"""Write one shard of imitation labels to disk (:mod:`dualgraph.rl.dataset`); a dataset is a multirun.

    python scripts/make_labels.py size=n10 shard=0          # one shard: data/labels/sizes/train-n10-...
    python scripts/make_labels.py -m hydra/launcher=joblib size=n5,n10,n20 shard=0,1,2,3
    python scripts/make_labels.py -m size=n10,n20 split=val shard=0             # held-out shards
    python scripts/make_labels.py -m size=n10,n20 shard=0,1 policy=outputs/.../final.pt   # DAgger shards

Each job labels ``episodes`` episodes of its size range (configs/size/*.yaml) and writes
``<out>/<split>-n<N>-m<lo>-<hi>-seed<seed>-shard<k>[-dagger-<policy hash>].npz`` atomically; a shard that
exists with the same spec is kept, so re-running a multirun only fills in what is missing. The launcher
(``hydra/launcher=joblib`` here, ``submitit_slurm`` on a cluster) runs the jobs in parallel; ``jobs=K`` also
splits one shard over K worker processes. ``scripts/train.py train.imitation_data=[data/labels/sizes]``
fits them (docs/experiments.md "Training across sizes").
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import logging  # noqa: E402

import hydra  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from dualgraph.experiments.config_groups import refuse_foreign_groups, register_help_resolver  # noqa: E402

log = logging.getLogger("make_labels")
CONFIGS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "configs")
register_help_resolver(CONFIGS)


def spec_of(cfg: dict):
    """The :class:`~dualgraph.rl.dataset.ShardSpec` of a job's config (every field checked; a bad value
    exits 2 with one line naming the key)."""
    from dualgraph.experiments.configs import check_labels, fail
    from dualgraph.physics.errors import ValidationError
    from dualgraph.rl.dataset import ShardSpec

    try:
        plain = check_labels(cfg)
        fields = {k: plain[k] for k in ShardSpec.__dataclass_fields__ if k in plain}
        spec = ShardSpec(**fields)
        if spec.policy is not None and not os.path.isfile(spec.policy):
            raise ValidationError("policy", f"no such checkpoint file: {spec.policy!r}")
    except ValidationError as exc:
        fail(str(exc))
    return spec


@hydra.main(version_base=None, config_path="../configs", config_name="labels")
def main(cfg: DictConfig) -> None:
    refuse_foreign_groups("make_labels")
    import torch

    from dualgraph.rl.dataset import write_shard
    from dualgraph.rl.progress import progress_bar

    torch.set_num_threads(1)
    plain = OmegaConf.to_container(cfg, resolve=True)
    spec = spec_of(plain)
    bar = progress_bar(spec.episodes, f"labelling {spec.name}", bool(plain["progress"]), unit="episode")
    path, written = write_shard(
        spec,
        str(plain["out"]),
        jobs=int(plain["jobs"]),
        overwrite=bool(plain["overwrite"]),
        progress=bar.update,
    )
    bar.close()
    if written:
        from dualgraph.rl.dataset import read_meta

        meta = read_meta(path)
        log.info("wrote %s: %d states of %d episodes in %.1f s", path, meta["states"], spec.episodes,
                 meta["label_seconds"])  # fmt: skip
    else:
        log.info("kept %s (a shard of the same spec exists)", path)


if __name__ == "__main__":
    main()
