# Evaluation of the hierarchy, the baseline and the heuristic planner (the paper's table).
# Every default is EvaluateConfig's (dexhier/evaluation/evaluate.py); this file and the presets
# hold only what differs from it. Any key can be overridden on the command line.
defaults:
  - evaluate_defaults
  - _self_
  - preset: smoke

sweeps:                     # robustness sweeps: sweep_<name>.csv/.md/.png
  progress: ${progress}
  objects:
    groups:                 # level name -> SceneConfig.objects
      train: [cylinder_short, cylinder_square, cylinder_tall, tennis_ball, apple, piggy_bank]
      heldout: [soft_cube, tiny_cube, lemon, ball_with_holes, squishy_ball, tennis_ball]
video:                      # rollout.mp4: rendered, goal and estimate as ghosts (needs EGL or OSMesa)
  progress: ${progress}
env:
  joint_noise: 0.005        # HORA's evaluation noise (training: 0.02 rad)
