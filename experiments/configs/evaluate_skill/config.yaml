# Rotation-skill evaluation (evaluate_skill.py): speed about each commanded axis and time to
# fall, per object of the training and held-out sets, for the teacher and/or the student.
defaults:
  - _self_
  - preset: smoke

stage: evaluate_skill
seed: 0
device: cpu
out_dir: runs/evaluate_skill
progress: true                # tqdm bars over the rollouts
plots: auto                   # auto (if matplotlib) | true | false (also turns the GIFs off)
episode_length: 400           # control steps per episode (20 s at 20 Hz)
episodes_per_variant: 4       # episodes per (axis, object variant): worlds = axes x variants x this
axes: [0, 1, 2, 3, 4, 5]      # commanded axes: +x, -x, +y, -y, +z, -z
object_sets: [train, held-out]   # dexhier.envs.objects TRAIN_OBJECTS / HELDOUT_OBJECTS
objects: null                 # null: every object of each set; a list keeps only those

teacher:
  checkpoint: null            # a train_skill_teacher checkpoint (path, run folder or "teacher" of record); null skips it ...
  allow_untrained: false      # ... unless this is set: a random teacher (smoke only)
  options:                    # the untrained teacher's TeacherConfig
    history_steps: 3
student:
  checkpoint: null            # a distill_skill checkpoint (path, run folder or "student" of record); null skips it ...
  allow_untrained: false      # ... unless this is set: a random student (smoke only)
  options:                    # the untrained student's StudentConfig
    history_steps: 30

video:                        # skill_<skill>_<axis>.mp4, rendered (stages/skill_eval.py SkillVideoConfig)
  enabled: true               # needs an OpenGL backend for MuJoCo (EGL or OSMesa)
  steps: 60

env:                          # the rotation env; num_worlds, depth and scene.objects are set per run
  episode_length: ${episode_length}
  stagger_episodes: false     # every world's first episode has the full length
  grasp_cache: default
  joint_noise: 0.005          # HORA's evaluation noise (training: 0.02 rad)
  object_pos_noise: 0.0
  object_rot_noise: 0.0
  use_graph: null
  randomization:
    enabled: true
    mass: [0.01, 0.25]
    com_offset: 0.01
    friction: [0.3, 3.0]
    kp: [2.9, 3.1]
    kd: [0.09, 0.11]
    push_prob: 0.25
    push_scale: 2.0

hydra:
  run:
    dir: ${out_dir}
  output_subdir: .hydra
  job:
    chdir: false
