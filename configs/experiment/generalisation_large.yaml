# @package _global_
# Beyond the paper: size generalisation at N = 20 UAVs, M = 50 tasks, whole episodes (every decision epoch
# re-planned), with the strong baselines (HEFT on all candidate links, local search from HEFT) and decision
# times. Policies: the generalisation experiment's own (trained at N = 5, M <= 6 by the sweeps, three seeds
# each, the same model keys, so trained once for both experiments: "Proposed", the default recipe at
# bench.recipe_train's budget, and "Proposed (paper recipe)") and the committed checkpoints, loaded, not
# trained (one job each, seed 0): the shipped one (the default recipe's full budget, N = 5) and the one
# fine-tuned across sizes (N = 5, 10, 20), each as its single forward pass (K = 1, greedy), the
# across-sizes one also as the learned search (PolicyMethod plan=search) with 2,000 simulations per
# decision epoch. 50 x 100 is not in it: local search alone takes about 15 s per decision there, hundreds
# of seconds per episode.
defaults:
  - base
  - _self_

bench:
  name: generalisation_large
  n_eval_seeds: 10
  grids:
    - {n_uavs: [20], n_tasks: [50], complexity: [0.5]}
  mode: greedy  # every policy's single forward pass (K = 1), as the generalisation experiment's
  k: 1

variants:
  heft: {label: HEFT, methods: [heft], seeds: [0]}
  heft_all: {label: HEFT (all links), methods: [heft_all], seeds: [0]}
  local_search: {label: Local search, methods: [local_search], seeds: [0]}
  greedy: {label: Greedy, methods: [greedy], seeds: [0]}
  default: {label: Proposed, learned: true, recipe: default}
  proposed: {label: Proposed (paper recipe), learned: true}
  shipped: {label: Proposed (shipped), learned: true, checkpoint: checkpoints/default.pt, seeds: [0]}
  sizes: {label: Proposed (across sizes), learned: true, checkpoint: checkpoints/sizes.pt, seeds: [0]}
  sizes_search:
    label: Learned search (across sizes)
    learned: true
    checkpoint: checkpoints/sizes.pt
    policy: {plan: search, max_evals: 2000}
    seeds: [0]

hydra:
  sweeper:
    params:
      variant: default,proposed,heft,heft_all,local_search,greedy,shipped,sizes,sizes_search
      seed: 0,1,2
