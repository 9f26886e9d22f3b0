# @package _global_
# One GPU: 400-step episodes, 32 per (axis, object variant): 96 per (axis, object) for the
# three-scale objects; every object of both sets.
device: cuda
episode_length: 400
episodes_per_variant: 32
video:
  steps: 200
