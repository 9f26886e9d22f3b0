# Stage 0b: distil the teacher into the student (depth + proprioception), DAgger style.
defaults:
  - _self_
  - preset: smoke

stage: distill_skill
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
  # depth_noise, depth_renderer (its camera too): nested options over the env's defaults,
  # e.g. +env.depth_noise.gaussian_std=0.005 +env.depth_renderer.camera.pos_std=0.0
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

teacher:
  checkpoint: null          # train_skill_teacher checkpoint (required in full)
  allow_untrained: false    # smoke only: a random teacher when checkpoint is null
  options:                  # the untrained teacher's TeacherConfig
    history_steps: 3

model:
  student:
    history_steps: 30
    latent_dim: 8
    d_model: 64
    num_heads: 4
    num_layers: 2
    ff_dim: 128
    head_hidden: [256, 128]
    activation: elu
    depth:
      channels: [8, 16, 32, 32]
      kernels: [7, 5, 3, 3]
      strides: [2, 2, 2, 2]

distill:
  lr: 3.0e-4
  action_coeff: 1.0         # > 0: the student's own action head learns only from this term
  epochs: 1
  minibatch_size: 32768
  max_grad_norm: 1.0

hydra:
  run:
    dir: ${out_dir}
  output_subdir: .hydra
  job:
    chdir: false
