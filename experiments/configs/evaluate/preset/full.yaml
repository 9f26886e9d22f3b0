# @package _global_
device: cuda
episodes: 1024
episode_length: 400
env:
  depth: true  # the student skill / baseline see rendered depth
