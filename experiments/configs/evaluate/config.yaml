# Evaluation of the hierarchy, the baseline and the heuristic planner (the paper's table).
defaults:
  - _self_
  - preset: smoke

stage: evaluate
seed: 0
device: cpu
out_dir: runs/evaluate
# Each checkpoint option: a checkpoint, a run folder, a checkpoint-of-record name, or a list of
# them, one per training seed (Table I's mean +- std); an estimator list pairs with its policy's
# list by position. null: those rows are missing (listed under the tables), unless allow_untrained.
planner_checkpoint: null      # train_planner runs: hierarchy/* and heuristic/* rows
estimator_checkpoint: null    # train_estimator runs on those planners: their stage-2 rows
baseline_checkpoint: null     # train_baseline runs: baseline/* rows
baseline_estimator_checkpoint: null   # the baseline's own estimators (train_estimator baseline_checkpoint=...)
allow_untrained: false        # smoke only: untrained networks
episodes: 64                  # episodes (= worlds) per row
episode_length: 400
protocols: [so3, single, multi]
progress: true                # tqdm bars over the table, the sweeps and the video
contenders:                   # table rows, <policy>/<state>: stage 1 (noisy) and stage 2 (estimate)
  - hierarchy/noisy
  - hierarchy/estimate
  - heuristic/noisy
  - heuristic/estimate        # the heuristic planner on the estimator's pose
  - baseline/noisy
  - baseline/estimate         # the baseline fed its own estimator's pose (baseline_estimator_checkpoint)
plots: auto                   # auto (if matplotlib) | true | false

sweeps:                       # robustness sweeps (stages/sweeps.py): sweep_<name>.csv/.md/.png
  contenders: [hierarchy/noisy, heuristic/noisy, baseline/noisy]
  protocol: so3
  progress: ${progress}
  noise:
    enabled: true
    levels: [[0.0, 0.0], [0.05, 0.005], [0.1, 0.01], [0.15, 0.015]]   # [sigma_r rad, sigma_p m]
  physics:
    enabled: true
    levels: [0.0, 0.5, 1.0, 1.5, 2.0]      # width of the env.randomization ranges (x training)
    fields: [mass, com_offset, friction, kp, kd, push_scale]
    floors: {mass: 0.005, friction: 0.05, kp: 0.5, kd: 0.005}   # lowest low end per range
  objects:
    enabled: true
    groups:                                # level name -> SceneConfig.objects
      train: [cylinder_short, cylinder_square, cylinder_tall, tennis_ball, apple, piggy_bank]
      heldout: [soft_cube, tiny_cube, lemon, ball_with_holes, squishy_ball, tennis_ball]

video:                        # rollout.mp4 (stages/video.py): rendered, goal and estimate as ghosts
  enabled: true               # needs an OpenGL backend for MuJoCo (EGL or OSMesa)
  contender: hierarchy/estimate
  protocol: so3
  steps: 60
  progress: ${progress}
training_curves:              # Fig. 3 (stages/plots.py): success vs agent steps, one plot per noise level
  hierarchy: []               # train_planner run folders, globs or record names (curve.csv + config.yaml), e.g. [runs/train_planner/*]
  baseline: []                # train_baseline run folders or globs
  key: episode_success        # share of the finished episodes that reached the goal
  thresholds: [0.85]          # success levels whose agent steps are compared (the speed-up)
  baseline_final_fraction: 0.9   # ... and 0.9 x the baseline's final success (null: not)
fig6:                         # Fig. 6 (stages/sweeps.py): the ablation and the input ladder, collated
  planner_runs: []            # train_planner run folders or globs, e.g. [runs/sweeps/<ablation>/*, runs/sweeps/<ladder>/*]
  estimator_runs: []          # train_estimator run folders or globs on those planners (stage 2)
  protocol: so3
curve_runs: []                # run folders of one stage over seeds -> mean +- std curves
curve_keys: [reward, success]

env:
  num_worlds: 4
  episode_length: 400
  grasp_cache: default
  joint_noise: 0.005        # DESIGN: 0.02 rad in training, 0.005 at evaluation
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

skill:
  kind: student             # kind of the untrained skill (teacher | student)
  options:                  # its network options (teacher: TeacherConfig; student: StudentConfig)
    history_steps: 30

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
  baseline:
    history_steps: 6
    use_depth: true
    hidden: [512, 256, 128]
    activation: elu
    init_std: 1.0


hydra:
  run:
    dir: ${out_dir}
  output_subdir: .hydra
  job:
    chdir: false
