# @package _global_
# One GPU, HORA's setting: 16,384 worlds, horizon 8, minibatch 32,768, 5 epochs.
device: cuda
float32_matmul_precision: high   # TF32 tensor cores for float32 matmuls
total_frames: 1_500_000_000
horizon: 8
checkpoint_every: 250   # 32.8M frames per segment
log_every: 5
env:
  num_worlds: 16384
ppo:
  epochs: 5
  minibatch_size: 32768
  cuda_graph: true  # one CUDA graph per minibatch step
