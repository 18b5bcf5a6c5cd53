# @package hydra.launcher
# submitit on this machine (one subprocess per job, all submitted at once, then waited for):
# `python scripts/benchmark.py -m experiment=NAME hydra/launcher=submitit_local`. Used by the tests; for long
# local sweeps prefer joblib (bounded parallelism).
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 120
cpus_per_task: 1
gpus_per_node: 0
tasks_per_node: 1
mem_gb: 4
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
