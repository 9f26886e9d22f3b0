# @package _global_
# One GPU: 16,384 worlds, horizon 8; one pass of 16,384-sample minibatches: one gradient step per
# env step, as HORA's stage 2.
device: cuda
float32_matmul_precision: high   # float32 matmuls on TF32 tensor cores
total_frames: 500_000_000
checkpoint_every: 250            # 32.8M frames per segment
log_every: 5
env:
  depth: true                    # the student sees rendered depth
  num_worlds: 16384
distill:
  minibatch_size: 16384
teacher:
  checkpoint: teacher            # the teacher of record (checkpoints/skill_teacher)
