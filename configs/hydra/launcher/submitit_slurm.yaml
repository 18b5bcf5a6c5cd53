# @package hydra.launcher
# A Slurm cluster (not available here; documented in docs/results_section.md):
#   python scripts/benchmark.py -m experiment=NAME hydra/launcher=submitit_slurm \
#       hydra.launcher.partition=cpu hydra.launcher.account=ACCOUNT
# One CPU per job (torch_threads: 1). results_dir and models_dir must be on a shared file system: the model
# store (models_dir) serialises two jobs needing the same policy with a file lock (fcntl), so the file system
# must support POSIX locks; otherwise run experiment=reward_convergence first and the others after it.
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 60
cpus_per_task: 1
gpus_per_node: null
tasks_per_node: 1
mem_gb: 4
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
partition: null
qos: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
account: null
signal_delay_s: 120
max_num_timeout: 2     # a timed-out job is resubmitted; training resumes from its checkpoint.pt
additional_parameters: {}
array_parallelism: 64
setup: null
