# @package _global_
# CPU smoke: untrained random teacher and student, 10-step episodes, one episode per (axis,
# variant), two objects per set, a small 4-frame video per skill and axis.
episode_length: 10
episodes_per_variant: 1
objects: [cylinder_square, tennis_ball, tiny_cube, lemon]
teacher:
  allow_untrained: true
student:
  allow_untrained: true
  options:
    d_model: 16
    num_heads: 2
    num_layers: 1
    ff_dim: 32
    head_hidden: [32]
video:
  steps: 4
  width: 96
  height: 72
