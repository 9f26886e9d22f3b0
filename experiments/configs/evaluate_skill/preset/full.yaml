# @package _global_
# One GPU: 32 episodes per (axis, object variant): 96 per (axis, object) for the three-scale
# objects; every object of both sets; the skills of record, and the zero-action reference.
device: cuda
episodes_per_variant: 32
teacher:
  checkpoint: teacher  # the teacher of record (checkpoints/skill_teacher); null skips it
student:
  checkpoint: student  # the student of record (checkpoints/skill_student); null skips it
hold: true
video:
  steps: 200
