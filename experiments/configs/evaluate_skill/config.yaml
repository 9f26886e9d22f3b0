# Rotation-skill evaluation: speed about each commanded axis and time to fall, per object of the
# training and held-out sets, for the teacher and/or the student. Every default is
# EvaluateSkillConfig's (dexhier/evaluation/evaluate_skill.py); this file and the presets hold
# only what differs from it.
defaults:
  - evaluate_skill_defaults
  - _self_
  - preset: smoke

env:                          # the rotation env; num_worlds, depth and scene.objects are set per run
  episode_length: ${episode_length}
  joint_noise: 0.005          # HORA's evaluation noise (training: 0.02 rad)
