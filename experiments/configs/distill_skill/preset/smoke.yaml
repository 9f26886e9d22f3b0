# @package _global_
# CPU smoke: 4 worlds, 3 iterations of 8 steps, a tiny student, a random teacher.
out_dir: runs/${stage}/smoke-seed${seed}
total_frames: 96
checkpoint_every: 2
env:
  num_worlds: 4
teacher:
  allow_untrained: true
model:
  student:
    d_model: 16
    num_heads: 2
    num_layers: 1
    ff_dim: 32
    head_hidden: [32]
distill:
  minibatch_size: 16
