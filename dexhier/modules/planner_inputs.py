"""The planner's observation vector o_plan, with the paper's ablation switches.

Input sets (cumulative, ``PlannerConfig.inputs``; K = ``history_steps`` = 6 by default; all
quaternions enter as 6-D; ζ = q_goal ⊗ conj(q)):

==================  ====================================================  ==============
``inputs``          features                                              width (K = 6)
==================  ====================================================  ==============
``quat_diff``       ζ_t                                                   6
``position``        ζ_t, s_t = (p_t, q_t), q_goal                          21
``history``         ζ_{t-5:t}, s_{t-5:t}, q_goal                           96
``plan_actions``    + a_plan_{t-6:t-1} (one-hot axis 7 [+ residual 16])   234 (96 + 138)
``proprioception``  + θ_{t-5:t}, joint targets_{t-5:t}                    426
==================  ====================================================  ==============

The sets are the rungs of the paper's input ladder (Fig. 6 right); its final model takes the
top one, ``proprioception`` (the default): "incorporating proprioception yields the best
performance". The lower rungs stay selectable for the ladder sweep
(``experiments/sweeps/ladder.yaml``). Without the residual head (``use_residual=False``) a
past action is the 7-D one-hot only (``plan_actions`` → 138). With skill feedback
(``use_skill_feedback=True``) the skill's z_t (8) is appended: the latent of the current step,
which the hierarchy computes before the planner acts (the skill's latent half reads no axis).

Keys read (``[B]`` batch): ``("history", "planner_state", "object_pos")`` [B, K, 3] and
``("history", "planner_state", "object_quat")`` [B, K, 4] (filled by ``PlannerStateSource``),
``"goal_quat"`` [B, 4], ``("history", "prev_plan", "axis")`` [B, K] int64 and
``("history", "prev_plan", "residual")`` [B, K, 16] (kept by ``HierarchicalPolicy``),
``("history", "joint_pos")`` / ``("history", "joint_target")`` [B, K, 16], and
``("skill", "z")`` [B, 8]. Only the keys the chosen set needs are read. Writes
``("plan", "obs")`` [B, width].

Example:
    >>> cfg = PlannerConfig(inputs="quat_diff", use_skill_feedback=False)
    >>> cfg.input_dim
    6
    >>> PlannerConfig().input_dim  # the paper's final model: proprioception and z
    434
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from dexhier import keys
from dexhier.axes import NUM_PLAN_AXES
from dexhier.modules.history import last_steps
from dexhier.modules.networks import check_activation, check_widths
from dexhier.rotations import quat_conjugate, quat_multiply, quat_to_rot6d

PLANNER_INPUT_SETS: tuple[str, ...] = ("quat_diff", "position", "history", "plan_actions", "proprioception")

HIST_STATE_POS = keys.history_key(keys.PLANNER_OBJECT_POS)
HIST_STATE_QUAT = keys.history_key(keys.PLANNER_OBJECT_QUAT)
HIST_PREV_AXIS = keys.history_key(keys.PREV_PLAN_AXIS)
HIST_PREV_RESIDUAL = keys.history_key(keys.PREV_PLAN_RESIDUAL)


@dataclass
class PlannerConfig:
    """Planner network and its ablation switches.

    Args:
        inputs: one of :data:`PLANNER_INPUT_SETS` (see the module docstring table); the
            paper's final model uses the top rung, ``proprioception``.
        use_residual: add the 16-D Gaussian residual head (off: the categorical only).
        use_skill_feedback: append the skill's z_t to the input.
        history_steps: K, steps of state/action history (6 in the paper).
        num_joints: hand joints (16). latent_dim: width of z (8).
        hidden: hidden widths of the 3-layer MLP. activation: their activation.
        residual_init_std: initial std of the residual head.
        axis_entropy_coeff, residual_entropy_coeff: PPO entropy weights per head; the residual
            weight is small because a 16-D Gaussian's entropy is ~16× a 7-way categorical's.
    """

    inputs: str = "proprioception"
    use_residual: bool = True
    use_skill_feedback: bool = True
    history_steps: int = 6
    num_joints: int = 16
    latent_dim: int = 8
    hidden: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    residual_init_std: float = 0.1
    axis_entropy_coeff: float = 0.01
    residual_entropy_coeff: float = 0.0

    def __post_init__(self):
        if self.inputs not in PLANNER_INPUT_SETS:
            raise ValueError(f"PlannerConfig.inputs={self.inputs!r}; choose one of {PLANNER_INPUT_SETS}")
        if self.history_steps < 1 or self.num_joints < 1 or self.latent_dim < 1:
            raise ValueError("PlannerConfig.history_steps, num_joints and latent_dim must be >= 1")
        if self.residual_init_std <= 0:
            raise ValueError(f"PlannerConfig.residual_init_std must be > 0, got {self.residual_init_std}")
        if self.axis_entropy_coeff < 0 or self.residual_entropy_coeff < 0:
            raise ValueError("PlannerConfig.axis_entropy_coeff and residual_entropy_coeff must be >= 0 (a negative "
                             f"weight rewards certainty), got {self.axis_entropy_coeff}, {self.residual_entropy_coeff}")
        check_widths(self.hidden, field="PlannerConfig.hidden")
        check_activation(self.activation, field="PlannerConfig.activation")

    def uses(self, input_set: str) -> bool:
        """Whether the features of ``input_set`` are part of the input."""
        return PLANNER_INPUT_SETS.index(self.inputs) >= PLANNER_INPUT_SETS.index(input_set)

    @property
    def state_steps(self) -> int:
        return self.history_steps if self.uses("history") else 1

    @property
    def prev_action_dim(self) -> int:
        return NUM_PLAN_AXES + (self.num_joints if self.use_residual else 0)

    @property
    def input_dim(self) -> int:
        """Width of ``("plan", "obs")``."""
        width = 6 * self.state_steps
        if self.uses("position"):
            width += 9 * self.state_steps + 6
        if self.uses("plan_actions"):
            width += self.history_steps * self.prev_action_dim
        if self.uses("proprioception"):
            width += self.history_steps * 2 * self.num_joints
        return width + (self.latent_dim if self.use_skill_feedback else 0)

    def entropy_coeffs(self) -> dict[tuple[str, str], float]:
        """``entropy_coeff`` mapping for ``ClipPPOLoss``, keyed by the composite entropy keys."""
        coeffs = {("plan", "axis_entropy"): self.axis_entropy_coeff}
        if self.use_residual:
            coeffs[("plan", "residual_entropy")] = self.residual_entropy_coeff
        return coeffs


class PlannerFeatures(TensorDictModuleBase):
    """Builds ``("plan", "obs")`` from the keys in the module docstring.

    Args:
        config: a :class:`PlannerConfig`.
    """

    def __init__(self, config: PlannerConfig):
        super().__init__()
        self.config = config
        in_keys = [HIST_STATE_QUAT, keys.GOAL_QUAT]
        if config.uses("position"):
            in_keys.append(HIST_STATE_POS)
        if config.uses("plan_actions"):
            in_keys += [HIST_PREV_AXIS] + ([HIST_PREV_RESIDUAL] if config.use_residual else [])
        if config.uses("proprioception"):
            in_keys += [keys.history_key(keys.JOINT_POS), keys.history_key(keys.JOINT_TARGET)]
        if config.use_skill_feedback:
            in_keys.append(keys.SKILL_Z)
        self.in_keys = in_keys
        self.out_keys = [keys.PLAN_OBS]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Works for rollout batches [B] and for collected data [B, T_rollout] in the PPO loss.
        cfg, k, nb = self.config, self.config.history_steps, tensordict.batch_dims
        quat = last_steps(tensordict.get(HIST_STATE_QUAT), cfg.state_steps, batch_ndim=nb)
        goal = tensordict.get(keys.GOAL_QUAT)
        zeta = quat_multiply(goal.unsqueeze(-2), quat_conjugate(quat))  # [..., S, 4]
        parts = [quat_to_rot6d(zeta).flatten(-2)]
        if cfg.uses("position"):
            pos = last_steps(tensordict.get(HIST_STATE_POS), cfg.state_steps, batch_ndim=nb)
            parts += [torch.cat([pos, quat_to_rot6d(quat)], -1).flatten(-2), quat_to_rot6d(goal)]
        if cfg.uses("plan_actions"):
            axis = last_steps(tensordict.get(HIST_PREV_AXIS), k, feature_ndim=0, batch_ndim=nb)
            prev = [nn.functional.one_hot(axis.long(), NUM_PLAN_AXES).to(quat.dtype)]
            if cfg.use_residual:
                prev.append(last_steps(tensordict.get(HIST_PREV_RESIDUAL), k, batch_ndim=nb))
            parts.append(torch.cat(prev, -1).flatten(-2))
        if cfg.uses("proprioception"):
            for key in (keys.JOINT_POS, keys.JOINT_TARGET):
                parts.append(last_steps(tensordict.get(keys.history_key(key)), k, batch_ndim=nb).flatten(-2))
        if cfg.use_skill_feedback:
            parts.append(tensordict.get(keys.SKILL_Z))
        tensordict.set(keys.PLAN_OBS, torch.cat(parts, dim=-1))
        return tensordict
