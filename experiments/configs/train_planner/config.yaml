# Stage 1: the planner over the frozen skill, PPO on the reorientation env.
# Every default is PlannerStageConfig's (dexhier/stages/planner.py); this file, the presets and
# the noise levels hold only what differs from it. Any key can be overridden on the command line.
defaults:
  - train_planner_defaults
  - _self_
  - preset: smoke
  - noise: stage1          # object-pose observation noise: none | stage1 | mid | high (noise/*.yaml)

env:
  stagger_episodes: true   # spread the first episodes over their length (each segment resets every world)
