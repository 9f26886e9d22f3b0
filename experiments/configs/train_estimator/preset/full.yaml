# @package _global_
# One GPU: 16,384 worlds, horizon 8, one pass of 32,768-step minibatches.
device: cuda
float32_matmul_precision: high   # TF32 matmuls: teacher 263.7k -> 280.2k, planner 208.4k -> 213.4k train frames/s (H100, 59a86a2)
total_frames: 500_000_000
horizon: 8
checkpoint_every: 250   # 32.8M frames per segment, about 3 min at 200k frames/s
log_every: 5
env:
  depth: true  # the student skill / baseline see rendered depth
  num_worlds: 16384
train:
  minibatch_size: 32768
skill:
  autocast: bf16  # the frozen skill in bf16: planner 191.8k -> 208.4k train frames/s (H100, 59a86a2)
