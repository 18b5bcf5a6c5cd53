# scripts/nl2exec.py: natural language -> task graph -> decision -> kinematic execution (paper Sec. IV-B).
defaults:
  - override hydra/help: groups  # --help: this script's config groups (none)
  - _self_

text: >-
  survey A at (20, 30) radius 5; then analyse B at (50, 60); C at (10, 80) after A and B;
  D at (70, 20) data 12 deadline 40

# Language model (OpenAI-compatible chat completions). base_url null: the offline controlled-phrasing parser.
llm:
  _target_: dualgraph.language.LLMClient
  base_url: null            # e.g. https://dashscope.aliyuncs.com/compatible-mode/v1 or http://127.0.0.1:8000/v1
  model: qwen-vl-plus
  api_key_env: DUALGRAPH_LLM_API_KEY
  timeout: 30.0
  max_retries: 2

seed: 0                     # draws the UAVs (generator ranges of docs/design.md#scenario)
scenario:
  n_uavs: 5
  formation: line           # random (uniform in the area) | line (take-off line along the bottom edge)
  spacing: 10.0             # m between UAVs of the line

# Decision: the trained policy when `checkpoint` is set (e.g. checkpoints/default.pt; its greedy decision),
# else the dualgraph.baselines method (greedy | nearest | resource | random | heft | oracle).
method: greedy
checkpoint: null
allocator: kkt              # kkt | exact | sca

control:
  _target_: dualgraph.physics.control.ControlConfig
  kp: 9.0
  kv: 6.0
  d_min: 2.0
  k0: 1.0
  k1: 2.0
  sensing_range: 60.0
  dt: 0.05
frame_size: 0.5             # Mbit per image frame

hydra:
  run:
    dir: outputs/nl2exec/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
