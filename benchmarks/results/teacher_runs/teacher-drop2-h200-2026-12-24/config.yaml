total_frames: 1500000000
checkpoint_every: 250
out_dir: /root/runs/teacher_drop_depth
horizon: 8
seed: 0
resume: auto
max_minutes: 7.83333
stop_by: 1798074532
log_every: 5
exploration: random
progress: false
keep_checkpoints: false
video_every: 0
video_steps: 100
crash_after_iteration: null
check_ranks: false
exact_resume: true
stage: train_skill_teacher
device: cuda
float32_matmul_precision: high
logger: csv
run_name: null
wandb_project: dexhier
rank_worlds: split
dist_timeout_minutes: 30.0
env:
  num_worlds: 16384
  scene:
    objects:
    - cylinder_short
    - cylinder_square
    - cylinder_tall
    - tennis_ball
    - apple
    - piggy_bank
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
    impratio: 1.0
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
  episode_length: 400
  stagger_episodes: true
  action_scale: 0.041666666666666664
  joint_noise: 0.02
  object_pos_noise: 0.0
  object_rot_noise: 0.0
  drop_height: 0.52
  drop_depth: 0.02
  drop_radius: null
  max_object_speed: 5.0
  nconmax: null
  njmax: null
  use_graph: null
  first_world: 0
  depth: false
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
stack:
  joint_history: 3
  object_history: 0
  scale_joints: true
  blank_depth: null
model:
  teacher:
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
    init_std: 1.0
ppo:
  lr: 0.005
  adaptive_kl: true
  target_kl: 0.02
  kl_lr_factor: 1.5
  lr_min: 1.0e-06
  lr_max: 0.01
  epochs: 5
  minibatch_size: 32768
  gamma: 0.99
  lmbda: 0.95
  clip_epsilon: 0.2
  clip_value: true
  critic_coeff: 4.0
  entropy_coeff: 0.0
  bounds_coeff: 0.0001
  bounds_limit: 1.1
  max_grad_norm: 1.0
  normalize_advantage: true
  advantage_norm_scope: batch
  normalize_value: true
  value_norm_momentum: 0.01
  cuda_graph: true
