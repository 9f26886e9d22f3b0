stage: train_skill_teacher
run_name: null
wandb_project: dexhier
seed: 0
device: cuda
out_dir: /root/out/run
resume: null
logger: csv
total_frames: 1500000000
horizon: 8
checkpoint_every: 50
log_every: 5
max_minutes: 2.5
progress: true
exploration: random
crash_after_iteration: null
env:
  num_worlds: 16384
  episode_length: 400
  grasp_cache: default
  joint_noise: 0.02
  object_pos_noise: 0.0
  object_rot_noise: 0.0
  depth: false
  use_graph: null
  axes:
  - 0
  - 1
  - 2
  - 3
  - 4
  - 5
  scene:
    objects:
    - cylinder_short
    - cylinder_square
    - cylinder_tall
    - tennis_ball
    - apple
    - piggy_bank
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
stack:
  joint_history: 3
  object_history: 0
  scale_joints: true
model:
  teacher:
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
    init_std: 1.0
ppo:
  lr: 0.005
  adaptive_kl: true
  target_kl: 0.02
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
  max_grad_norm: 1.0
  normalize_advantage: true
  normalize_value: true
  value_norm_momentum: 0.01
