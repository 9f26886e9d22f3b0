# @package _global_
# One GPU: 16,384 worlds, horizon 8, minibatch 32,768, 5 epochs (HORA's PPO).
device: cuda
float32_matmul_precision: high   # TF32 matmuls: teacher 263.7k -> 280.2k, planner 208.4k -> 213.4k train frames/s (H100, 59a86a2)
total_frames: 2_000_000_000
horizon: 8
checkpoint_every: 250   # 32.8M frames per segment, about 3 min at 200k frames/s
log_every: 5
env:
  depth: true  # the student skill / baseline see rendered depth
  num_worlds: 16384
ppo:
  epochs: 5
  minibatch_size: 32768
  cuda_graph: true  # one CUDA graph per minibatch step: +17 % planner, +4 % teacher frames/s (H200, 27b80f4)
