# @package env
# Observation noise on the object pose: the paper's robustness level, where the baseline fails.
object_rot_noise: 0.15    # sigma_r (rad)
object_pos_noise: 0.015   # sigma_p (m)
