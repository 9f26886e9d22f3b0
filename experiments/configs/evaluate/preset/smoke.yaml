# @package _global_
# CPU smoke: 4 episodes of 10 steps per row, untrained tiny networks, one protocol, two levels
# per sweep, a 6-frame video.
episodes: 4
episode_length: 10
protocols: [so3]
sweeps:
  noise:
    levels: [[0.0, 0.0], [0.15, 0.015]]
  physics:
    levels: [0.0, 2.0]
video:
  steps: 6
  width: 96
  height: 72
allow_untrained: true
skill:
  options:
    d_model: 16
    num_heads: 2
    num_layers: 1
    ff_dim: 32
    head_hidden: [32]
model:
  planner:
    hidden: [64, 64, 64]
  estimator:
    d_model: 16
    num_heads: 2
    num_layers: 1
    ff_dim: 32
  baseline:
    hidden: [64, 64]
