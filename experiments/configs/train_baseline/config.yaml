# The from-scratch baseline: flat PPO on the reorientation env, goal reward plus HORA's penalties.
# Every default is BaselineStageConfig's (dexhier/stages/baseline.py); this file and the presets
# hold only what differs from it. Any key can be overridden on the command line.
defaults:
  - train_baseline_defaults
  - _self_
  - preset: smoke

env:
  stagger_episodes: true   # spread the first episodes over their length (each segment resets every world)
  # HORA's penalties beside the goal reward (the paper: "similar reward and penalty terms"),
  # -w_linvel|v_obj|_1 - w_pose|q - q_init|^2 - w_torque|tau|^2 - w_work(tau.qdot)^2, with HORA's
  # weights as the starting values (untuned for reorientation).
  w_linvel: 0.3
  w_pose: 0.3
  w_torque: 0.1
  w_work: 2.0
