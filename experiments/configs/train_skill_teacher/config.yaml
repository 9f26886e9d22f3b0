# Stage 0a: the privileged teacher skill, PPO on the rotation env (HORA's stage 1).
# Every default is TeacherStageConfig's (dexhier/stages/teacher.py); this file and the presets
# hold only what differs from it. Any key can be overridden on the command line.
defaults:
  - train_skill_teacher_defaults
  - _self_
  - preset: smoke

env:
  stagger_episodes: true   # spread the first episodes over their length (each segment resets every world)
