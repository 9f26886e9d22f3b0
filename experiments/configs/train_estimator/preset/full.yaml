# @package _global_
# One GPU: 16,384 worlds, horizon 8, one pass of 32,768-step minibatches.
device: cuda
float32_matmul_precision: high   # TF32 tensor cores for float32 matmuls
total_frames: 500_000_000
horizon: 8
checkpoint_every: 250   # 32.8M frames per segment
log_every: 5
env:
  depth: true  # the student skill / baseline see rendered depth
  num_worlds: 16384
planner_checkpoint: planner  # the planner of record (checkpoints/planner)
train:
  minibatch_size: 32768
skill:
  autocast: bf16  # the frozen skill runs in bf16
