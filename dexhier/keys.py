"""TensorDict key names shared by the envs, the modules and the training code.

Env observations (batch ``[B]``) are plain keys such as ``"joint_pos"``; the envs' reward
terms and metrics sit under ``"info"`` (``info_key("torque")``, ``[B, 1]``). Histories are the same
names under the ``"history"`` prefix with a time dimension before the feature dimension,
``[B, T, D]``, oldest first and current step last, as TorchRL's ``CatFrames`` builds them with
``dim=-2`` (for example ``CatFrames(N=30, dim=-2, in_keys=["joint_pos"],
out_keys=[("history", "joint_pos")])``).

Example:
    >>> history_key("joint_pos")
    ('history', 'joint_pos')
    >>> history_key(("estimate", "object_pos"))
    ('history', 'estimate', 'object_pos')
    >>> info_key("sim_faults")
    ('info', 'sim_faults')
"""

from __future__ import annotations

from tensordict.utils import NestedKey

# Env outputs.
JOINT_POS = "joint_pos"  # [B, 16]
JOINT_TARGET = "joint_target"  # [B, 16] PD targets in force (set by the previous action)
OBJECT_POS = "object_pos"  # [B, 3] ground truth
OBJECT_QUAT = "object_quat"  # [B, 4] wxyz ground truth
OBJECT_POS_OBS = "object_pos_obs"  # [B, 3] noisy
OBJECT_QUAT_OBS = "object_quat_obs"  # [B, 4] noisy
PRIV_INFO = "priv_info"  # [B, priv_dim]
DEPTH = "depth"  # [B, 1, H, W]
ROT_AXIS = "rot_axis"  # [B, 3] commanded rotation axis (rotation env)
ROT_AXIS_ID = "rot_axis_id"  # [B] int64 in 0..5, its index (+x, -x, +y, -y, +z, -z)
GOAL_QUAT = "goal_quat"  # [B, 4] (reorientation env)
GOAL_DISTANCE = "goal_distance"  # [B, 1] rad from the object's orientation to the goal
GOAL_REACHED = "goal_reached"  # [B, 1] bool: within the success threshold this step
SUCCESS = "success"  # [B, 1] bool: the task's success at this step
INFO = "info"  # reward terms and metrics, each ("info", name) [B, 1]
SIM_FAULTS: NestedKey = (INFO, "sim_faults")  # [B, 1] int64: the physics faulted this step
REWARD = "reward"  # [B, 1]
DONE, TERMINATED, TRUNCATED = "done", "terminated", "truncated"  # [B, 1] bool each
ACTION = "action"  # [B, 16] what the env applies

# Env inputs.
RESET = "_reset"  # [B, 1] bool: the worlds a partial reset restarts
COMMANDED_AXIS_ID = "commanded_axis_id"  # [B] int64 reset input of the rotation env: each world's axis

# Written by the modules.
DEPTH_EMBEDDING = "depth_embedding"  # [B, 32] embedding of the current depth frame
PLAN_AXIS: NestedKey = ("plan", "axis")  # [B] int64 in 0..6, see axes.PLAN_AXIS_NAMES
PLAN_RESIDUAL: NestedKey = ("plan", "residual")  # [B, 16]
PLAN_ROT_AXIS: NestedKey = ("plan", "rot_axis")  # [B, 3] unit vector of the chosen axis
PLAN_OBS: NestedKey = ("plan", "obs")  # [B, planner input width]
SKILL_ACTION: NestedKey = ("skill", "action")  # [B, 16] deterministic skill action
SKILL_SCALE: NestedKey = ("skill", "scale")  # [B, 16] exploration std of the skill
SKILL_Z: NestedKey = ("skill", "z")  # [B, 8] extrinsics latent z_t (axis-free)
SKILL_ENCODING: NestedKey = ("skill", "encoding")  # [B, d_model] the student's axis-free history encoding
ESTIMATE_POS: NestedKey = ("estimate", "object_pos")  # [B, 3]
ESTIMATE_QUAT: NestedKey = ("estimate", "object_quat")  # [B, 4] unit, wxyz
# Previous planner actions, as an observation (a_plan_{t-1}); their history is the planner's
# a_plan_{t-6:t-1} input.
PREV_PLAN_AXIS: NestedKey = ("prev_plan", "axis")  # [B] int64
PREV_PLAN_RESIDUAL: NestedKey = ("prev_plan", "residual")  # [B, 16]
# The object state the planner reads; PlannerStateSource fills these histories from either
# the noisy observations or the estimator.
PLANNER_OBJECT_POS: NestedKey = ("planner_state", "object_pos")
PLANNER_OBJECT_QUAT: NestedKey = ("planner_state", "object_quat")
STATE_VALUE = "state_value"  # [B, 1]


def info_key(name: str) -> tuple[str, str]:
    """The key of the env's reward term or metric ``name``: ``("info", name)``, ``[B, 1]``."""
    return (INFO, name)


def history_key(key: NestedKey) -> tuple[str, ...]:
    """The history key of ``key``: ``("history", *key)``; holds ``[B, T, *feature]``."""
    return ("history", key) if isinstance(key, str) else ("history", *key)
