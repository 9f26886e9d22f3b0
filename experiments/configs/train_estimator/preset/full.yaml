# @package _global_
# One GPU: 16,384 worlds, horizon 8, one pass of EstimatorTrainConfig's minibatches.
device: cuda
float32_matmul_precision: high   # float32 matmuls on TF32 tensor cores
total_frames: 500_000_000
checkpoint_every: 250            # 32.8M frames per segment
log_every: 5
env:
  depth: true                    # the student skill sees rendered depth
  num_worlds: 16384
planner_checkpoint: planner      # the planner of record (checkpoints/planner)
skill:
  autocast: bf16                 # the frozen skill runs in bf16
