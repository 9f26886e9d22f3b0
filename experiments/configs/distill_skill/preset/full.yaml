# @package _global_
# One GPU: 16,384 worlds, horizon 8, one pass of 32,768-step minibatches.
device: cuda
total_frames: 500_000_000
horizon: 8
checkpoint_every: 250   # 32.8M frames per segment, about 3 min at 200k frames/s
log_every: 5
env:
  depth: true  # the student skill / baseline see rendered depth
  num_worlds: 16384
distill:
  minibatch_size: 32768
