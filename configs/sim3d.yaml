# scripts/sim3d.py: the application case in a rigid-body engine (pybullet, headless, software renderer).
# mode=run: text -> task graph -> decision -> 3-D flight with cameras and detection (one plan);
# mode=experiment: makespan vs task-graph complexity for Proposed, HEFT and Greedy
# (grid: configs/experiment/sim3d.yaml, bench.sim3d; `+sweep.<key>=...` overrides it);
# mode=plot: redraw the experiment's figure from results_dir/summary.csv.
defaults:
  - override hydra/help: groups  # --help: this script's config groups (none)
  - _self_

mode: run
quick: false                # run: the 3-task quick_text (the CI scenario); experiment: 1 seed x 2 complexities
text: >-
  survey A at (20, 30) radius 5; analyse B at (80, 40); C at (50, 70) after A and B;
  D at (70, 20) data 12 deadline 40
quick_text: "survey A at (20, 30) radius 5; analyse B at (80, 40); C at (50, 70) after A and B"
graph: null                 # a task-graph JSON file (as `python -m dualgraph nl2graph` prints); overrides text

# Language model (OpenAI-compatible chat completions). base_url null: the offline controlled-phrasing parser.
llm:
  _target_: dualgraph.language.LLMClient
  base_url: null
  model: qwen-vl-plus
  api_key_env: DUALGRAPH_LLM_API_KEY
  timeout: 30.0
  max_retries: 2

seed: 0                     # draws the UAVs (generator ranges of docs/design.md#scenario)
scenario:
  n_uavs: 5
  formation: line           # random | line (take-off line along the bottom edge)
  spacing: 10.0

# Decision: the trained policy when `checkpoint` is set (e.g. checkpoints/default.pt), else the baseline.
method: greedy
checkpoint: null
allocator: kkt

control:                    # horizontal position loop: PD + CBF safety filter (dualgraph.physics.control)
  _target_: dualgraph.physics.control.ControlConfig
  kp: 9.0
  kv: 6.0
  d_min: 2.0
  k0: 1.0
  k1: 2.0
  sensing_range: 60.0
  dt: 0.05                  # a whole number of physics steps (sim.hz)
frame_size: 0.5             # Mbit per image frame: round(L_m / frame_size) frames per task
save_frames: true           # PNGs into <run dir>/frames/

sim:                        # dualgraph.app.sim3d.SimConfig
  hz: 240.0
  cruise_altitude: 15.0
  climb_speed: 3.0
  tilt_limit: 60.0
  t_max: null               # null: 3 x timeline makespan + 120 s
  camera: {width: 128, height: 96, fov: 70.0}
  target_size: 1.6
  target_height: 0.3
  match_tol: 1.0
detector:                   # dualgraph.app.sim3d.ColourDetector
  min_red: 90
  ratio: 2.0
  min_area: 4

sweep: {}                   # mode=experiment: overrides of bench.sim3d, e.g. +sweep.n_seeds=1
results_dir: results/sim3d  # mode=experiment: runs.csv, summary.csv, metadata.json
figure: figures/sim3d_makespan.png
overwrite: false             # mode=experiment / plot: replace existing results and figure (they are committed)

hydra:
  run:
    dir: outputs/sim3d/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
