# @package _global_
# One GPU: 1,024 episodes per row.
device: cuda
episodes: 1024
env:
  depth: true  # the student skill / baseline see rendered depth
sweeps:
  objects:
    groups:   # added to train/heldout: each held-out object on its own
      soft_cube: [soft_cube]
      tiny_cube: [tiny_cube]
      lemon: [lemon]
      ball_with_holes: [ball_with_holes]
      squishy_ball: [squishy_ball]
      tennis_ball: [tennis_ball]
video:
  steps: 200
