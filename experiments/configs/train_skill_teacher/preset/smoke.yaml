# @package _global_
# CPU smoke: 4 worlds, 3 iterations of 8 steps, small networks.
out_dir: runs/${stage}/smoke-seed${seed}
total_frames: 96
checkpoint_every: 2
env:
  num_worlds: 4
model:
  teacher:
    extrinsics_hidden: [32, 16]
    actor_hidden: [64, 64]
ppo:
  epochs: 2
  minibatch_size: 16
