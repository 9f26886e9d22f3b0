"""``RotationEnv``: rotate the held object about a commanded axis (the skill task, HORA).

Reward per control step, with ω the object's angular velocity (world), k the commanded axis:

    r = 1.0·clip(ω·k, −0.5, 0.5) − 0.3‖v_obj‖₁ − 0.3‖q − q_init‖² − 0.1‖τ‖² − 2.0(τ·q̇)²

(τ terms averaged over the substeps). Each term, already weighted, is reported under
``("info", name)``. The axis is one of ±x, ±y, ±z, fixed for the episode: drawn at reset, or
commanded by the caller through ``commanded_axis_id`` (long ``[N]``, 0..5 = +x, −x, +y, −y, +z,
−z; −1 = draw) in the reset TensorDict. It is a separate key from the ``rot_axis_id``
observation, which auto-resets carry over and must not pin the next episode's axis.
Episodes last 400 steps and terminate when the object leaves the hand.

Example:
    >>> from dexhier.envs import RotationEnv, RotationConfig
    >>> env = RotationEnv(RotationConfig(num_worlds=2, grasp_cache=None))  # doctest: +SKIP
    >>> td = env.rollout(3)  # doctest: +SKIP
    >>> td["next", "reward"].shape  # doctest: +SKIP
    torch.Size([2, 3, 1])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchrl.data import Categorical

from dexhier.envs.base import InHandEnv
from dexhier.envs.config import InHandConfig
from dexhier.specs import real_box

COMMANDED_AXIS = "commanded_axis_id"  # reset input: the caller's axis per world (-1 = draw)
AXES = torch.tensor([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=torch.float32)


@dataclass(frozen=True)
class RotationConfig(InHandConfig):
    """``InHandConfig`` plus the HORA reward weights.

    Args:
        angvel_clip: ω·k is clipped to ±angvel_clip (rad/s).
        w_rotate / w_linvel / w_pose / w_torque / w_work: reward weights (penalties positive).
        axes: the axis ids drawn at reset (default all six).
    """

    angvel_clip: float = 0.5
    w_rotate: float = 1.0
    w_linvel: float = 0.3
    w_pose: float = 0.3
    w_torque: float = 0.1
    w_work: float = 2.0
    axes: tuple[int, ...] = (0, 1, 2, 3, 4, 5)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.axes or any(a not in range(6) for a in self.axes):
            raise ValueError(f"RotationConfig.axes must be ids in 0..5 (+x,-x,+y,-y,+z,-z), got {self.axes}")


class RotationEnv(InHandEnv):
    """The axis-conditioned rotation skill task.

    Args:
        config: ``RotationConfig`` (defaults: HORA's task, 16 worlds on the CPU).

    Extra keys (batch ``[N]``): ``rot_axis`` (3, unit vector), ``rot_axis_id`` (long, 0..5)
    and, under ``("info", …)``, the weighted terms ``rotate_reward``, ``linvel_penalty``,
    ``pose_penalty``, ``torque_penalty``, ``work_penalty`` (1 each).
    """

    _reward_terms = ("rotate_reward", "linvel_penalty", "pose_penalty", "torque_penalty", "work_penalty")

    def __init__(self, config: RotationConfig | None = None) -> None:
        cfg = config or RotationConfig()
        self._axes = AXES.to(torch.device(cfg.device))
        n = cfg.num_worlds
        self._axis_id = torch.zeros(n, dtype=torch.long, device=self._axes.device)
        self._axis_choices = torch.tensor(cfg.axes, dtype=torch.long, device=self._axes.device)
        self._caller_axis = torch.full((n,), -1, dtype=torch.long, device=self._axes.device)
        super().__init__(cfg)

    def _task_specs(self) -> dict:
        n = self.batch_size
        return {"rot_axis": real_box((*n, 3), device=self.device, low=-1.0, high=1.0),
                "rot_axis_id": Categorical(6, shape=n, device=self.device)}

    def _apply_reset_options(self, tensordict) -> None:
        self._caller_axis.fill_(-1)
        if tensordict is not None and COMMANDED_AXIS in tensordict.keys():
            ids = tensordict.get(COMMANDED_AXIS).reshape(self.batch_size).long()
            if ((ids < -1) | (ids > 5)).any():
                raise ValueError(f"{COMMANDED_AXIS} must be in 0..5 (+x,-x,+y,-y,+z,-z), or -1 to draw one")
            self._caller_axis.copy_(ids)

    def _task_reset(self, mask: torch.Tensor) -> None:
        u = torch.rand(mask.shape, generator=self._gen, device=self.device)
        drawn = self._axis_choices[(u * len(self._axis_choices)).long().clamp_max(len(self._axis_choices) - 1)]
        chosen = torch.where(self._caller_axis >= 0, self._caller_axis, drawn)
        self._axis_id.copy_(torch.where(mask, chosen, self._axis_id))

    def _task_step(self) -> None:
        cfg, m = self.config, self.metrics.as_dict()
        lin, ang = self.sim.object_velocity()
        axis = self._axes[self._axis_id]
        q = self.sim.data.qpos[:, :16]
        terms = torch.stack([
            cfg.w_rotate * (ang * axis).sum(-1).clamp(-cfg.angvel_clip, cfg.angvel_clip),
            -cfg.w_linvel * lin.abs().sum(-1),
            -cfg.w_pose * ((q - self._init_qpos[:, :16]) ** 2).sum(-1),
            -cfg.w_torque * m["torque_sq"],
            -cfg.w_work * m["power_sq"],
        ], dim=-1)
        self._terms.copy_(terms)
        self._reward.copy_(terms.sum(-1))

    def _task_obs(self) -> dict[str, torch.Tensor]:
        return {"rot_axis": self._axes[self._axis_id], "rot_axis_id": self._axis_id}
