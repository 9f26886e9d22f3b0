# @package _global_
# One GPU: 16,384 worlds, horizon 8, PPOConfig's minibatches and epochs (HORA's PPO).
device: cuda
float32_matmul_precision: high   # float32 matmuls on TF32 tensor cores
total_frames: 2_000_000_000
checkpoint_every: 250            # 32.8M frames per segment
log_every: 5
env:
  depth: true                    # the baseline sees rendered depth
  num_worlds: 16384
ppo:
  cuda_graph: true               # one CUDA graph per minibatch step
