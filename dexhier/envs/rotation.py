"""``RotationEnv``: rotate the held object about a commanded axis (the skill task, HORA).

Reward per control step, with ω the object's angular velocity (world), k the commanded axis:

    r = 1.0·clip(ω·k, −0.5, 0.5) − 0.3‖v_obj‖₁ − 0.3‖q − q_init‖² − 0.1‖τ‖² − 2.0(τ·q̇)²

(τ terms averaged over the substeps; the penalties are ``dexhier.envs.metrics.penalty_terms``,
shared with the reorientation env). Each term, already weighted, is reported under
``("info", name)``. The axis is one of ±x, ±y, ±z, fixed for the episode: drawn at reset from
``RotationConfig.axes``, or commanded by the caller. Episodes last 400 steps and terminate
when the object leaves the hand.

The commanded axis is a reset input: ``commanded_axis_id`` (long ``[N]``, 0..5 = +x, −x, +y,
−y, +z, −z; −1 = draw) in the TensorDict given to ``reset``. It is declared in ``state_spec``,
so a ``TransformedEnv`` (the stages' stack, or any a user builds) forwards it to this env; the
env does not opt into TorchRL's ``set_state`` (it restores no simulation state), so TorchRL
passes the key on as it is, with no ``set_state`` argument. A partial reset (``"_reset"``)
applies the command of the reset worlds only. A command applies to the reset it comes with:
the reset reports ``commanded_axis_id`` as −1, so a TensorDict carried into a later reset (an
auto-reset, which passes the done mask only anyway) draws afresh; the episode's axis is the
``rot_axis_id`` observation, itself never read at reset. An axis that cannot be honoured (not
long ``[N]``, not in −1..5, or outside ``RotationConfig.axes``) raises ``ValueError``.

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
from torchrl.data import Bounded, Categorical, Composite

from dexhier import keys
from dexhier.axes import NUM_ROTATION_AXES, axis_vectors
from dexhier.envs.base import InHandEnv
from dexhier.envs.config import InHandConfig
from dexhier.envs.metrics import PENALTY_TERMS, penalty_terms
from dexhier.specs import real_box

COMMANDED_AXIS = keys.COMMANDED_AXIS_ID  # reset input: the caller's axis per world
DRAW = -1  # the commanded-axis value "draw one from RotationConfig.axes"
AXES = axis_vectors()[:NUM_ROTATION_AXES]  # [6, 3]: +x, -x, +y, -y, +z, -z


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
    ``pose_penalty``, ``torque_penalty``, ``work_penalty`` (1 each); the reset input
    ``commanded_axis_id`` (long, state; see the module docstring).
    """

    _reward_terms = ("rotate_reward", *PENALTY_TERMS)

    def __init__(self, config: RotationConfig | None = None) -> None:
        cfg = config or RotationConfig()
        self._axes = AXES.to(torch.device(cfg.device))
        n = cfg.num_worlds
        self._axis_id = torch.zeros(n, dtype=torch.long, device=self._axes.device)
        self._axis_choices = torch.tensor(cfg.axes, dtype=torch.long, device=self._axes.device)
        self._caller_axis = torch.full((n,), DRAW, dtype=torch.long, device=self._axes.device)
        super().__init__(cfg)

    def _task_specs(self) -> dict:
        n = self.batch_size
        return {keys.ROT_AXIS: real_box((*n, 3), device=self.device, low=-1.0, high=1.0),
                keys.ROT_AXIS_ID: Categorical(NUM_ROTATION_AXES, shape=n, device=self.device)}

    def _make_spec(self) -> None:
        super()._make_spec()
        n = self.batch_size
        axis = Bounded(DRAW, 5, shape=n, dtype=torch.long, device=self.device)
        self.state_spec = Composite({COMMANDED_AXIS: axis}, shape=n, device=self.device)

    def _apply_reset_options(self, tensordict) -> dict[str, torch.Tensor]:
        self._caller_axis.fill_(DRAW)
        if tensordict is not None and COMMANDED_AXIS in tensordict.keys():
            self._caller_axis.copy_(self._checked_command(tensordict.get(COMMANDED_AXIS)))
        return {COMMANDED_AXIS: torch.full_like(self._caller_axis, DRAW)}

    def _checked_command(self, ids: torch.Tensor) -> torch.Tensor:
        """``ids`` on the env's device, or ``ValueError`` naming what cannot be honoured."""
        if ids.dtype != torch.long or ids.shape != self.batch_size:
            raise ValueError(f"{COMMANDED_AXIS} must be a long tensor of shape {tuple(self.batch_size)} "
                             f"(one axis id per world), got {ids.dtype} {tuple(ids.shape)}")
        ids = ids.to(self.device)
        allowed = torch.cat([self._axis_choices, self._axis_choices.new_tensor([DRAW])])
        bad = ~torch.isin(ids, allowed)
        if bad.any():
            raise ValueError(f"{COMMANDED_AXIS} {ids[bad].tolist()} (worlds {bad.nonzero().flatten().tolist()}) "
                             f"cannot be honoured: this env takes the axis ids {list(self.config.axes)} "
                             f"(0..5 = +x,-x,+y,-y,+z,-z; RotationConfig.axes) or {DRAW} to draw one")
        return ids

    def _task_reset(self, mask: torch.Tensor) -> None:
        u = torch.rand(mask.shape, generator=self._gen, device=self.device)
        drawn = self._axis_choices[(u * len(self._axis_choices)).long().clamp_max(len(self._axis_choices) - 1)]
        chosen = torch.where(self._caller_axis == DRAW, drawn, self._caller_axis)
        self._axis_id.copy_(torch.where(mask, chosen, self._axis_id))

    def _task_step(self) -> None:
        cfg = self.config
        _, ang = self.sim.object_velocity()
        axis = self._axes[self._axis_id]
        terms = torch.stack([
            cfg.w_rotate * (ang * axis).sum(-1).clamp(-cfg.angvel_clip, cfg.angvel_clip),
            *penalty_terms(cfg, self.sim, self.metrics, self._init_qpos[:, :16]),
        ], dim=-1)
        self._terms.copy_(terms)
        self._reward.copy_(terms.sum(-1))

    def _task_obs(self) -> dict[str, torch.Tensor]:
        return {keys.ROT_AXIS: self._axes[self._axis_id], keys.ROT_AXIS_ID: self._axis_id}
