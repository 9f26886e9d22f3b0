# @package _global_
# A couple of minutes on the CPU: the teacher of record turns one training object and one
# held-out object about each of the six axes (200-step episodes, one per object variant), with
# the table and a rollout per axis (GIF; MP4 with the video extra).
episode_length: 200
episodes_per_variant: 1
objects: [cylinder_square, lemon]
teacher:
  checkpoint: teacher
video:
  steps: 200
  width: 320
  height: 240
