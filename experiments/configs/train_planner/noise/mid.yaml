# @package env
# Observation noise on the object pose: between the paper's two levels.
object_rot_noise: 0.1    # sigma_r (rad)
object_pos_noise: 0.01   # sigma_p (m)
