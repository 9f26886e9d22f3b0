# Stage 0a: privileged teacher skill, PPO on the rotation env (HORA's values unless noted).
defaults:
  - _self_
  - preset: smoke

stage: train_skill_teacher
run_name: null            # W&B / CSV run name (default: the stage name)
wandb_project: dexhier
seed: 0
device: cpu
float32_matmul_precision: highest   # highest | high (TF32 tensor cores on CUDA) | medium: torch.set_float32_matmul_precision
out_dir: runs/${stage}/seed${seed}   # one folder per seed; a fresh run refuses a folder holding a checkpoint
resume: null              # null | auto | latest | path of a checkpoint (or its folder)
logger: auto              # auto (wandb if installed, else csv) | wandb | csv | none
total_frames: 2048        # env frames = worlds x steps
horizon: 8                # control steps per world per iteration
checkpoint_every: 2       # iterations per checkpoint segment (see dexhier.training.trainer)
keep_checkpoints: false   # also keep ckpt_<iteration>.pt at each checkpoint (latest.pt only by default)
exact_resume: true       # reset the env each checkpoint segment so resume= is exact; false runs episodes through (no saw-tooth)
log_every: 1
max_minutes: null         # wall-clock budget: checkpoint and stop when spent
progress: true
exploration: random
crash_after_iteration: null   # testing aid: hard-exit after this iteration
video_every: 0            # log a rendered rollout video every N iterations (0: off; needs OpenGL)
video_steps: 100          # control steps per video

env:
  num_worlds: 4
  episode_length: 400
  stagger_episodes: true    # spread the first episodes over their length (each segment resets every world)
  grasp_cache: default
  joint_noise: 0.02
  object_pos_noise: 0.0
  object_rot_noise: 0.0
  depth: false
  use_graph: null
  axes: [0, 1, 2, 3, 4, 5]
  scene:
    objects: [cylinder_short, cylinder_square, cylinder_tall, tennis_ball, apple, piggy_bank]
  randomization:
    enabled: true
    mass: [0.01, 0.25]
    com_offset: 0.01
    friction: [0.3, 3.0]
    kp: [2.9, 3.1]
    kd: [0.09, 0.11]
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
    extrinsics_hidden: [256, 128]
    actor_hidden: [512, 256, 128]
    activation: elu
    normalize_obs: true     # running mean/std of the proprioception (HORA) ...
    obs_clip: 5.0           # ... the normalised values clipped to ±obs_clip (HORA: 5)
    init_std: 1.0

ppo:
  lr: 5.0e-3
  adaptive_kl: true
  target_kl: 0.02
  kl_lr_factor: 1.5         # adaptive rate: ÷ above 2·target_kl, × below target_kl/2 (HORA: 1.5)
  lr_min: 1.0e-6
  lr_max: 1.0e-2
  epochs: 5
  minibatch_size: 32768
  gamma: 0.99
  lmbda: 0.95
  clip_epsilon: 0.2
  clip_value: true
  critic_coeff: 4.0
  bounds_coeff: 1.0e-4      # HORA: means of the Gaussian head beyond ±bounds_limit are penalised
  bounds_limit: 1.1
  entropy_coeff: 0.0
  max_grad_norm: 1.0
  normalize_advantage: true
  advantage_norm_scope: batch   # batch: once per collected batch (HORA) | minibatch: per minibatch (TorchRL)
  normalize_value: true
  value_norm_momentum: 0.01
  cuda_graph: false        # one CUDA graph per minibatch step (CUDA only; preset=full turns it on)

hydra:
  run:
    dir: ${out_dir}
  output_subdir: .hydra
  job:
    chdir: false
