# @package _global_
# CPU smoke: 4 worlds, 3 iterations of 8 steps, tiny student, random teacher.
device: cpu
out_dir: runs/${stage}/smoke-seed${seed}
total_frames: 96
horizon: 8
checkpoint_every: 2
env:
  num_worlds: 4
teacher:
  allow_untrained: true
model:
  student:
    history_steps: 30
    d_model: 16
    num_heads: 2
    num_layers: 1
    ff_dim: 32
    head_hidden: [32]
distill:
  minibatch_size: 16
