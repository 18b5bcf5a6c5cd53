# @package hydra.launcher
# Local parallel sweeps: `python scripts/benchmark.py -m experiment=NAME hydra/launcher=joblib`.
# Overrides the hydra-joblib-launcher plugin's config of the same name (all fields spelled out). One job per
# core on the 2-core machines; each job runs torch on one thread (torch_threads: 1).
_target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
n_jobs: 2
backend: null
prefer: processes
require: null
verbose: 0
timeout: null
pre_dispatch: 2*n_jobs
batch_size: 1          # one (variant, seed) job per dispatch: jobs differ a lot in length
temp_folder: null
max_nbytes: null
mmap_mode: r
