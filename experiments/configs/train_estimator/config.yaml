# Stage 2: state estimator on rollouts of the policy driven by the estimates: the hierarchy
# (planner_checkpoint) or, for the baseline's own estimator (no skill z), the baseline (baseline_checkpoint).
defaults:
  - _self_
  - preset: smoke

stage: train_estimator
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

env:
  num_worlds: 4
  episode_length: 400
  stagger_episodes: true    # spread the first episodes over their length (each segment resets every world)
  grasp_cache: default
  joint_noise: 0.02
  object_pos_noise: 0.005   # sigma_p (m), the paper's stage 1
  object_rot_noise: 0.05    # sigma_r (rad)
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

planner_checkpoint: null   # train_planner checkpoint (required in full) ...
baseline_checkpoint: null  # ... or a train_baseline checkpoint, e.g. baseline (of record; then planner_checkpoint=null): its own estimator
allow_untrained: false     # smoke only: untrained planner + skill from the options below
skill:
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
  estimator:
    use_skill_feedback: null   # null: follows the policy (the hierarchy's z; none for the baseline)
    window: 16
    pose_history: 6
    d_model: 64
    num_heads: 4
    num_layers: 2
    ff_dim: 128

train:
  lr: 3.0e-4
  pos_coeff: 100.0
  quat_coeff: 1.0
  epochs: 1
  minibatch_size: 32768
  max_grad_norm: 1.0
  max_rot: 0.8              # reset an episode when the estimate is off by > 0.8 rad
  max_pos: 0.03             # ... or > 3 cm

hydra:
  run:
    dir: ${out_dir}
  output_subdir: .hydra
  job:
    chdir: false
