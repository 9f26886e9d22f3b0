# @package _global_
# One GPU, HORA's setting: 16,384 worlds, horizon 8, PPOConfig's minibatches and epochs.
device: cuda
float32_matmul_precision: high   # float32 matmuls on TF32 tensor cores
total_frames: 1_500_000_000
checkpoint_every: 250            # 32.8M frames per segment
log_every: 5
env:
  num_worlds: 16384
ppo:
  cuda_graph: true               # one CUDA graph per minibatch step
