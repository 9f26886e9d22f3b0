# @package env
# Observation noise on the object pose: the paper's stage 1 (its reported success rates).
object_rot_noise: 0.05    # sigma_r (rad)
object_pos_noise: 0.005   # sigma_p (m)
