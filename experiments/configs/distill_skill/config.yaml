# Stage 0b: distil the teacher into the student (depth + proprioception), DAgger style.
# Every default is DistillStageConfig's (dexhier/stages/distill.py); this file and the presets
# hold only what differs from it. Any key can be overridden on the command line.
defaults:
  - distill_skill_defaults
  - _self_
  - preset: smoke

env:
  stagger_episodes: true   # spread the first episodes over their length (each segment resets every world)
