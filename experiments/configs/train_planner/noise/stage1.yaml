# @package env
# Observation noise on the object pose: the paper's stage 1 (its reported success rates),
# ReorientConfig's default noise.
