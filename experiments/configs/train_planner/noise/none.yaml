# @package env
# Observation noise on the object pose: no noise.
object_rot_noise: 0.0    # sigma_r (rad)
object_pos_noise: 0.0   # sigma_p (m)
