# Stage 2: the state estimator on rollouts of the policy driven by its estimates: the hierarchy
# (planner_checkpoint) or, for the baseline's own estimator (no skill z), the baseline
# (baseline_checkpoint). Every default is EstimatorStageConfig's (dexhier/stages/estimator.py);
# this file and the presets hold only what differs from it.
defaults:
  - train_estimator_defaults
  - _self_
  - preset: smoke

env:
  stagger_episodes: true   # spread the first episodes over their length (each segment resets every world)
