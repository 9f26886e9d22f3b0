"""``ReorientEnv``: bring the held object to a goal orientation (the planner's task).

Goals (fixed per episode, in the world frame, relative to the object's start orientation for
the paper's protocols):

- ``"so3"``:    uniform over SO(3);
- ``"single"``: one of ±x, ±y, ±z by π/2 or π;
- ``"multi"``:  two different canonical axes, π/2 each, composed.

Reward r = 1 / (d + ε) + λ_s·1(success) + HORA's penalties, d the rotation distance (rad) to
the goal. The penalties are the rotation skill's (``dexhier.envs.metrics.penalty_terms``:
−w_linvel‖v_obj‖₁ − w_pose‖q − q_init‖² − w_torque‖τ‖² − w_work(τ·q̇)²), weights 0 by default:
the planner acts through the skill, which brings its smoothness; the from-scratch baseline sets
them (the paper trains it with "similar reward and penalty terms"). Success
when d < ``success_threshold`` (not on a step whose physics faulted or whose object fell out of
the hand). Reaching the goal ends the episode (``terminate_on_success``, a termination: no
value is bootstrapped past it), so an episode ends by success, by a drop or at its length;
``goal_reached`` tells a success from a drop. The object state the policy sees is noisy (σ_r, σ_p; the
paper's stage 1 uses 0.05 rad and 0.005 m). The env takes the final 16-D joint action; the
planner and the skill live in the policy (``dexhier.modules``).

The goal is not a reset input: the env draws it at every reset and a caller cannot set it
(``goal_quat`` is an observation; one in a reset TensorDict is not read, and the env declares
no ``state_spec`` entry, so a ``TransformedEnv`` would not forward it anyway).

Example:
    >>> from dexhier.envs import ReorientEnv, ReorientConfig
    >>> env = ReorientEnv(ReorientConfig(num_worlds=2, grasp_cache=None, goal="single"))  # doctest: +SKIP
    >>> env.reset()["goal_quat"].shape  # doctest: +SKIP
    torch.Size([2, 4])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torchrl.data import Unbounded

from dexhier import keys
from dexhier.envs.base import InHandEnv
from dexhier.envs.config import InHandConfig
from dexhier.envs.metrics import PENALTY_TERMS, PENALTY_WEIGHTS, penalty_terms
from dexhier.envs.rotation import AXES
from dexhier.rotations import (
    axis_angle_to_quat,
    quat_distance,
    quat_multiply,
    quat_normalize,
)
from dexhier.specs import real_box

GOAL_PROTOCOLS = ("so3", "single", "multi")


@dataclass(frozen=True)
class ReorientConfig(InHandConfig):
    """``InHandConfig`` plus the goal protocol and reward.

    Args:
        goal: one of ``GOAL_PROTOCOLS``.
        success_threshold: rotation distance counted as success (rad).
        reward_eps: ε of 1 / (d + ε).
        success_bonus: λ_s.
        w_linvel / w_pose / w_torque / w_work: weights of HORA's penalties (≥ 0; 0 leaves a
            term out of the reward, it is still reported, as 0).
        terminate_on_success: end the episode (terminated) when the goal is reached, as the
            paper's planner and baseline train and are evaluated; off, an episode runs its
            whole length and may leave the goal again.
    """

    object_pos_noise: float = 0.005
    object_rot_noise: float = 0.05
    goal: str = "so3"
    success_threshold: float = 0.4
    reward_eps: float = 0.1
    success_bonus: float = 10.0
    terminate_on_success: bool = True
    w_linvel: float = 0.0
    w_pose: float = 0.0
    w_torque: float = 0.0
    w_work: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        negative = {name: getattr(self, name) for name in PENALTY_WEIGHTS if getattr(self, name) < 0}
        if negative:
            raise ValueError(f"ReorientConfig penalty weights must be >= 0 (a penalty is subtracted), got {negative}")
        if self.goal not in GOAL_PROTOCOLS:
            raise ValueError(f"ReorientConfig.goal must be one of {GOAL_PROTOCOLS}, got {self.goal!r}")
        if not 0 < self.success_threshold < math.pi:
            raise ValueError(f"success_threshold must be in (0, π), got {self.success_threshold}")
        if self.reward_eps <= 0:
            raise ValueError(f"reward_eps must be > 0, got {self.reward_eps}")


def sample_goal_rotation(protocol: str, n: int, gen: torch.Generator, axes: torch.Tensor) -> torch.Tensor:
    """``[n, 4]`` rotations (wxyz) drawn by ``protocol``; for so3, uniform (Shoemake).

    ``axes``: the ``[6, 3]`` canonical axes on the target device (passed in so that no host
    copy happens inside a captured graph).
    """
    device = axes.device
    if protocol == "so3":
        u = torch.rand(n, 3, generator=gen, device=device)
        a, b = torch.sqrt(1 - u[:, 0]), torch.sqrt(u[:, 0])
        t1, t2 = 2 * math.pi * u[:, 1], 2 * math.pi * u[:, 2]
        return torch.stack([b * torch.cos(t2), a * torch.sin(t1), a * torch.cos(t1), b * torch.sin(t2)], -1)
    first = torch.randint(0, 6, (n,), generator=gen, device=device)
    if protocol == "single":
        angle = torch.where(torch.rand(n, generator=gen, device=device) < 0.5, math.pi / 2, math.pi)
        return axis_angle_to_quat(axes[first] * angle[:, None])
    # multi: a second axis not parallel to the first (ids 2k, 2k+1 share a line)
    shift = torch.randint(1, 3, (n,), generator=gen, device=device) * 2
    second = (first // 2 * 2 + shift) % 6 + torch.randint(0, 2, (n,), generator=gen, device=device)
    q1 = axis_angle_to_quat(axes[first] * math.pi / 2)
    q2 = axis_angle_to_quat(axes[second] * math.pi / 2)
    return quat_multiply(q2, q1)


class ReorientEnv(InHandEnv):
    """Goal-conditioned in-hand reorientation.

    Args:
        config: ``ReorientConfig``.

    Extra keys (batch ``[N]``): ``goal_quat`` (4, wxyz), ``goal_distance`` (1, rad, ground
    truth), ``goal_reached`` (1, bool: ``success`` at some step of this episode so far, so at
    an episode's last step it is the paper's per-episode success) and, weighted, the reward
    terms ``("info", "distance_reward")``, ``("info", "success_bonus")``, ``("info",
    "linvel_penalty")``, ``"pose_penalty"``, ``"torque_penalty"``, ``"work_penalty"``.
    """

    _reward_terms = ("distance_reward", "success_bonus", *PENALTY_TERMS)

    def __init__(self, config: ReorientConfig | None = None) -> None:
        cfg = config or ReorientConfig()
        self._goal = torch.zeros(cfg.num_worlds, 4, device=torch.device(cfg.device))
        self._goal[:, 0] = 1.0
        self._distance = torch.zeros(cfg.num_worlds, device=torch.device(cfg.device))
        self._reached = torch.zeros(cfg.num_worlds, dtype=torch.bool, device=torch.device(cfg.device))
        self._axes = AXES.to(torch.device(cfg.device))
        super().__init__(cfg)

    def _task_specs(self) -> dict:
        n = self.batch_size
        return {keys.GOAL_QUAT: real_box((*n, 4), device=self.device, low=-1.0, high=1.0),
                keys.GOAL_DISTANCE: real_box((*n, 1), device=self.device, low=0.0),
                keys.GOAL_REACHED: Unbounded(shape=(*n, 1), dtype=torch.bool, device=self.device)}

    def _task_reset(self, mask: torch.Tensor) -> None:
        _, quat = self.sim.object_pose()
        rel = sample_goal_rotation(self.config.goal, self.config.num_worlds, self._gen, self._axes)
        goal = quat_normalize(quat_multiply(rel, quat))
        self._goal.copy_(torch.where(mask[:, None], goal, self._goal))
        self._distance.copy_(quat_distance(quat, self._goal))
        self._reached.masked_fill_(mask, False)

    def _task_step(self) -> None:
        cfg = self.config
        _, quat = self.sim.object_pose()
        self._distance.copy_(quat_distance(quat, self._goal))
        # a faulted world was rewound to its start pose: no success can come from that pose;
        # nor from an object that fell out of the hand (terminated by the drop check above)
        success = (self._distance < cfg.success_threshold) & ~self._faults & ~self._terminated
        self._success.copy_(success)
        self._reached.logical_or_(success)
        terms = torch.stack([1.0 / (self._distance + cfg.reward_eps), cfg.success_bonus * success.float(),
                             *penalty_terms(cfg, self.sim, self.metrics, self._init_qpos[:, :16])], -1)
        self._terms.copy_(terms)
        self._reward.copy_(terms.sum(-1))
        if cfg.terminate_on_success:
            self._terminated.logical_or_(success)

    def _task_obs(self) -> dict[str, torch.Tensor]:
        return {keys.GOAL_QUAT: self._goal, keys.GOAL_DISTANCE: self._distance[:, None],
                keys.GOAL_REACHED: self._reached[:, None]}
