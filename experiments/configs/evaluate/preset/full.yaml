# @package _global_
device: cuda
episodes: 1024
episode_length: 400
