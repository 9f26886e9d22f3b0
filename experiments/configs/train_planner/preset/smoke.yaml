# @package _global_
# CPU smoke: 4 worlds, 3 iterations of 8 steps, tiny networks, a random student skill.
out_dir: runs/${stage}/smoke-seed${seed}
total_frames: 96
checkpoint_every: 2
env:
  num_worlds: 4
skill:
  allow_untrained: true
  options:
    d_model: 16
    num_heads: 2
    num_layers: 1
    ff_dim: 32
    head_hidden: [32]
model:
  planner:
    hidden: [64, 64, 64]
ppo:
  epochs: 2
  minibatch_size: 16
