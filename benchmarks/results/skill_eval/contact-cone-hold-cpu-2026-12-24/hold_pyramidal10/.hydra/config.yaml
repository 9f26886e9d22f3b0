stage: evaluate_skill
seed: 0
device: cpu
out_dir: benchmarks/results/skill_eval/contact-cone-hold-cpu-2026-12-24/hold_pyramidal10
progress: true
plots: false
episode_length: 200
episodes_per_variant: 8
axes:
- 0
- 1
- 2
- 3
- 4
- 5
object_sets:
- train
- held-out
objects:
- cylinder_square
- lemon
teacher:
  checkpoint: null
  allow_untrained: false
  options:
    num_joints: 16
    history_steps: 3
    priv_dim: 9
    latent_dim: 8
    extrinsics_hidden:
    - 256
    - 128
    actor_hidden:
    - 512
    - 256
    - 128
    activation: elu
    normalize_obs: true
    obs_clip: 5.0
student:
  checkpoint: null
  allow_untrained: false
  options:
    num_joints: 16
    history_steps: 30
    latent_dim: 8
    depth:
      channels:
      - 8
      - 16
      - 32
      - 32
      kernels:
      - 7
      - 5
      - 3
      - 3
      strides:
      - 2
      - 2
      - 2
      - 2
      activation: elu
    d_model: 64
    num_heads: 4
    num_layers: 2
    ff_dim: 128
    head_hidden:
    - 256
    - 128
    latent_hidden:
    - 128
    activation: elu
hold: true
video:
  enabled: false
  steps: 200
  width: 320
  height: 240
  sheet_columns: 6
env:
  scene:
    user_objects: []
    scale_jitter: 0.025
    seed: 0
    hand:
      kp: 3.0
      kd: 0.1
      torque_limit: 0.5
      joint_friction: 0.01
      armature: 0.001
      base_pos:
      - 0.0
      - 0.0
      - 0.5
      self_collision: true
    timestep: 0.008333333333333333
    iterations: 20
    ls_iterations: 10
    cone: pyramidal
    impratio: 10
    ccd_iterations: null
    ccd_tolerance: null
    multiccd: true
    hull_vertices: 64
    round_primitives: true
    box_box_primitive: true
    group_candidates: null
  randomization:
    enabled: true
    mass:
    - 0.01
    - 0.25
    com_offset: 0.01
    friction:
    - 0.3
    - 3.0
    kp:
    - 2.9
    - 3.1
    kd:
    - 0.09
    - 0.11
    push_prob: 0.25
    push_scale: 2.0
    push_decay: 0.9
    push_decay_interval: 0.08
  grasp_cache: default
  episode_length: ${episode_length}
  stagger_episodes: false
  action_scale: 0.041666666666666664
  joint_noise: 0.005
  object_pos_noise: 0.0
  object_rot_noise: 0.0
  drop_height: 0.52
  drop_depth: null
  drop_radius: null
  max_object_speed: 5.0
  nconmax: null
  njmax: null
  use_graph: null
  first_world: 0
  depth_points: 1024
  angvel_clip: 0.5
  w_rotate: 1.0
  w_linvel: 0.3
  w_pose: 0.3
  w_torque: 0.1
  w_work: 2.0
  axes:
  - 0
  - 1
  - 2
  - 3
  - 4
  - 5
