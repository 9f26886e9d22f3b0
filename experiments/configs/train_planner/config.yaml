# Stage 1: planner over the frozen skill, PPO on the reorientation env.
defaults:
  - _self_
  - preset: smoke
  - noise: stage1           # object-pose observation noise: none | stage1 | mid | high (noise/*.yaml)

stage: train_planner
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
  # object_rot_noise / object_pos_noise: from the noise group above (or set them directly)
  goal: so3                 # so3 | single | multi
  success_threshold: 0.4
  reward_eps: 0.1
  success_bonus: 10.0       # lambda_s
  terminate_on_success: true   # reaching the goal ends the episode
  depth: false
  # depth_noise, depth_renderer (its camera too): nested options over the env's defaults,
  # e.g. +env.depth_noise.gaussian_std=0.005 +env.depth_renderer.camera.pos_std=0.0
  use_graph: null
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

skill:
  checkpoint: null          # train_skill_teacher / distill_skill checkpoint (required in full)
  allow_untrained: false    # smoke only: a random skill when checkpoint is null
  kind: student             # kind of the untrained skill (teacher | student)
  options:                  # its network options (teacher: TeacherConfig; student: StudentConfig)
    history_steps: 30
  autocast: null            # bf16 | fp16: the frozen skill's arithmetic in that precision (CUDA rollouts)

model:
  planner:
    inputs: proprioception  # input ladder rung (PLANNER_INPUT_SETS); the top one is the paper's final model
    use_residual: true
    use_skill_feedback: true
    history_steps: 6
    hidden: [512, 256, 128]
    activation: elu
    residual_init_std: 0.1
    axis_entropy_coeff: 0.01
    residual_entropy_coeff: 0.0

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
  # entropy: per head, model.planner.axis_entropy_coeff / residual_entropy_coeff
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
