"""Benchmark experiments of the paper's Sec. IV-A (docs/design.md#evaluation): jobs, the model store,
metadata, predictor
accuracy and task-graph statistics. Plain Python (no Hydra); ``scripts/benchmark.py`` is the Hydra glue.

- **Job**: one (experiment, variant, training seed). It writes ``results/<experiment>/<variant>-s<seed>/``:
  ``episodes.csv`` (:class:`~dualgraph.evaluation.EpisodeRecord` s), ``curve.csv`` (learned variants: the
  training curve), ``prediction.csv`` (predictor errors, when asked) and, last, ``metadata.json`` (git commit,
  config, seeds, library versions, wall times). A job directory with ``metadata.json`` is finished: a re-run
  skips it unless forced.
- **Variant**: a method of an experiment (:class:`Variant`): a learned policy (config overrides such as
  ``{"model": {"rounds": 3}}`` or ``{"split": "none"}``) or baselines by name, with the evaluation's
  ``reconfigure`` and the largest ``n_tasks`` it accepts.
- **Model store** ``outputs/models/<key>/``: a learned variant's policy is keyed by a hash of everything that
  defines its training (:func:`model_key`), so experiments share it and each policy trains once; training
  resumes from ``checkpoint.pt`` after an interruption, and ``train_log.csv`` keeps every logged scalar.
- **Merging**: :mod:`dualgraph.experiments.merging`.
- **Predictor accuracy**: at each decision epoch, ``1 - |T_hat - T| / T`` with ``T_hat`` the policy's
  predicted ``T_total`` for the decision it executes and ``T`` the makespan of holding that decision to the
  end (the env's ``label_makespan``, the predictor's training label); reported as ``1 -`` mean relative
  error."""

from __future__ import annotations

from dualgraph.experiments.prediction import accuracy_summary, prediction_rows
from dualgraph.experiments.provenance import (
    LIBRARIES,
    METADATA,
    git_info,
    library_versions,
    write_json,
    write_metadata,
)
from dualgraph.experiments.store import (
    CURVE_COLUMNS,
    CURVE_METRICS,
    ScalarLog,
    curve_rows,
    model_key,
    read_scalar_log,
    train_or_load,
)
from dualgraph.experiments.task_graphs import dag_layers, task_graph_examples, task_graph_stats
from dualgraph.experiments.variants import BASELINE_LABELS, Variant, clear_job, is_finished, job_name

__all__ = [
    "BASELINE_LABELS",
    "CURVE_COLUMNS",
    "CURVE_METRICS",
    "LIBRARIES",
    "METADATA",
    "ScalarLog",
    "Variant",
    "accuracy_summary",
    "clear_job",
    "curve_rows",
    "dag_layers",
    "git_info",
    "is_finished",
    "job_name",
    "library_versions",
    "model_key",
    "prediction_rows",
    "read_scalar_log",
    "task_graph_examples",
    "task_graph_stats",
    "train_or_load",
    "write_json",
    "write_metadata",
]
