# @package _global_
# CPU smoke: 4 worlds, 3 iterations of 8 steps, an untrained tiny planner, skill and estimator.
out_dir: runs/${stage}/smoke-seed${seed}
total_frames: 96
checkpoint_every: 2
env:
  num_worlds: 4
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
train:
  minibatch_size: 16
