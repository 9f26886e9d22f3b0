"""Baselines: the paper's from-scratch policy (actor and critic) and a learning-free heuristic
planner, also on the state a hierarchy's state source selects (:class:`PlannerStateHeuristic`).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> td = TensorDict({"object_quat_obs": torch.tensor([[1.0, 0, 0, 0]]),
    ...     "goal_quat": torch.tensor([[0.7071, 0, 0, 0.7071]])}, [1])
    >>> int(HeuristicPlanner()(td)["plan", "axis"])  # +z reduces the error fastest
    4
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.modules import ProbabilisticActor

from dexhier import keys
from dexhier.axes import NUM_ROTATION_AXES, STOP_INDEX, axis_vectors
from dexhier.modules.depth_encoder import DepthEncoder, DepthEncoderConfig
from dexhier.modules.history import last_steps
from dexhier.modules.networks import build_mlp, check_activation, check_widths
from dexhier.modules.skill_policy import make_skill_ppo_actor
from dexhier.rotations import (
    axis_angle_to_quat,
    quat_distance,
    quat_multiply,
    quat_to_rot6d,
)

BASELINE_LOC = ("baseline", "loc")
BASELINE_SCALE = ("baseline", "scale")


@dataclass
class FromScratchConfig:
    """From-scratch baseline sizes.

    Args:
        num_joints: hand joints (16). history_steps: K steps of every history input (6).
        use_depth: include the current depth frame's 32-D embedding.
        depth: the CNN layout. hidden, activation: MLP widths and activation.
        init_std: initial exploration std.
    """

    num_joints: int = 16
    history_steps: int = 6
    use_depth: bool = True
    depth: DepthEncoderConfig | None = None
    hidden: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    init_std: float = 1.0

    def __post_init__(self):
        if self.num_joints < 1 or self.history_steps < 1:
            raise ValueError("FromScratchConfig.num_joints and history_steps must be >= 1")
        check_widths(self.hidden, field="FromScratchConfig.hidden")
        check_activation(self.activation, field="FromScratchConfig.activation")
        self.depth = self.depth or DepthEncoderConfig()

    @property
    def input_dim(self) -> int:
        """θ and targets (2·16) + noisy pose (3 + 6) per step, goal (6), depth (32)."""
        per_step = 2 * self.num_joints + 9
        return self.history_steps * per_step + 6 + (self.depth.embedding_dim if self.use_depth else 0)


class FromScratchNet(TensorDictModuleBase):
    """Deterministic part of the baseline; writes ``("baseline", "loc")`` [B, 16].

    Reads ``("history", "joint_pos")``, ``("history", "joint_target")`` [B, K, 16] (the targets
    carry the previous actions: target_t = target_{t-1} + a_{t-1}/24), ``("history",
    "object_pos_obs")`` [B, K, 3], ``("history", "object_quat_obs")`` [B, K, 4], ``"goal_quat"``
    [B, 4] and, with ``use_depth``, ``"depth"`` [B, 1, H, W] (current frame).

    Args:
        config: a :class:`FromScratchConfig`.
    """

    def __init__(self, config: FromScratchConfig):
        super().__init__()
        self.config = config
        self.history_in_keys = [keys.history_key(k) for k in (keys.JOINT_POS, keys.JOINT_TARGET, keys.OBJECT_POS_OBS)]
        self.in_keys = [*self.history_in_keys, keys.history_key(keys.OBJECT_QUAT_OBS), keys.GOAL_QUAT]
        self.in_keys += [keys.DEPTH] if config.use_depth else []
        self.out_keys = [BASELINE_LOC]
        self.depth_encoder = DepthEncoder(config.depth) if config.use_depth else None
        self.mlp = build_mlp(config.input_dim, config.hidden, config.num_joints, activation=config.activation)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        k = self.config.history_steps
        quat = last_steps(tensordict.get(keys.history_key(keys.OBJECT_QUAT_OBS)), k)
        parts = [last_steps(tensordict.get(key), k) for key in self.history_in_keys]
        parts = [torch.cat([*parts, quat_to_rot6d(quat)], -1).flatten(1), quat_to_rot6d(tensordict.get(keys.GOAL_QUAT))]
        if self.depth_encoder is not None:
            parts.append(self.depth_encoder(tensordict.get(keys.DEPTH)))
        tensordict.set(BASELINE_LOC, self.mlp(torch.cat(parts, -1)))
        return tensordict


def make_from_scratch_actor(config: FromScratchConfig | None = None) -> ProbabilisticActor:
    """The baseline's Gaussian PPO actor: samples ``"action"`` [B, 16], ``"action_log_prob"``."""
    config = config or FromScratchConfig()
    return make_skill_ppo_actor(
        FromScratchNet(config), action_dim=config.num_joints, init_std=config.init_std,
        loc_key=BASELINE_LOC, scale_key=BASELINE_SCALE,
    )  # fmt: skip


class HeuristicPlanner(TensorDictModuleBase):
    """Greedy axis choice: the canonical axis whose small rotation most reduces the error.

    Reads ``"object_quat_obs"`` [B, 4] and ``"goal_quat"`` [B, 4]; writes ``("plan", "axis")``
    [B] int64 and ``("plan", "residual")`` [B, 16] zeros. Each candidate applies a rotation of
    ``probe_angle`` about a palm-frame axis (left-multiplied, like the skill's rotation of the
    object in the hand frame); STOP when the error is below ``success_threshold`` radians.

    Args:
        success_threshold: the env's success angle (rad).
        probe_angle: size of the test rotation (rad).
        num_joints: residual width.
    """

    def __init__(self, *, success_threshold: float = 0.1, probe_angle: float = 0.1, num_joints: int = 16):
        super().__init__()
        if success_threshold <= 0 or probe_angle <= 0:
            raise ValueError("success_threshold and probe_angle must be positive radians")
        self.success_threshold, self.probe_angle, self.num_joints = success_threshold, probe_angle, num_joints
        self.in_keys = [keys.OBJECT_QUAT_OBS, keys.GOAL_QUAT]
        self.out_keys = [keys.PLAN_AXIS, keys.PLAN_RESIDUAL]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        quat, goal = tensordict.get(keys.OBJECT_QUAT_OBS), tensordict.get(keys.GOAL_QUAT)
        probes = axis_angle_to_quat(axis_vectors(dtype=quat.dtype, device=quat.device)[:NUM_ROTATION_AXES] * self.probe_angle)
        moved = quat_multiply(probes.unsqueeze(0), quat.unsqueeze(1))  # [B, 6, 4]
        axis = quat_distance(moved, goal.unsqueeze(1)).argmin(dim=-1)
        done = quat_distance(quat, goal) < self.success_threshold
        tensordict.set(keys.PLAN_AXIS, torch.where(done, torch.full_like(axis, STOP_INDEX), axis))
        tensordict.set(keys.PLAN_RESIDUAL, quat.new_zeros(*quat.shape[:-1], self.num_joints))
        return tensordict


__all__ = ["FromScratchConfig", "FromScratchNet", "HeuristicPlanner", "make_from_scratch_actor"]


class BaselineCritic(TensorDictModuleBase):
    """Value of the baseline's observation: ``FromScratchNet`` features → MLP → ``"state_value"``.

    in_keys: those of ``FromScratchNet``; out_keys: ``"state_value"`` [*batch, 1]. Accepts any
    batch shape (collected ``[N, T]`` data is flattened for the network).

    Args:
        config: the baseline's :class:`FromScratchConfig`.

    Example:
        >>> critic = BaselineCritic(FromScratchConfig(use_depth=False, hidden=(16,)))
        >>> critic.out_keys
        ['state_value']
    """

    def __init__(self, config: FromScratchConfig) -> None:
        super().__init__()
        self.net = FromScratchNet(config)
        self.net.mlp = build_mlp(config.input_dim, config.hidden, 1, activation=config.activation)
        self.in_keys, self.out_keys = list(self.net.in_keys), [keys.STATE_VALUE]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        flat = tensordict.select(*self.in_keys).reshape(-1)
        value = self.net(flat).get(BASELINE_LOC)
        tensordict.set(keys.STATE_VALUE, value.reshape(*tensordict.shape, 1))
        return tensordict


PLANNER_STATE_QUAT = keys.history_key(keys.PLANNER_OBJECT_QUAT)  # [B, K, 4], filled by PlannerStateSource


class PlannerStateHeuristic(TensorDictModuleBase):
    """``HeuristicPlanner`` on the planner state chosen by the hierarchy's state source: the
    noisy pose in stage 1, the estimator's in stage 2.

    Reads ``("history", "planner_state", "object_quat")`` [B, K, 4] (its last step) and
    ``"goal_quat"`` [B, 4]; writes ``("plan", "axis")`` [B] and ``("plan", "residual")`` [B, 16].
    The env's ``"object_quat_obs"`` is left untouched.

    Args:
        heuristic: the planner to drive.

    Example:
        >>> PlannerStateHeuristic(HeuristicPlanner()).in_keys
        [('history', 'planner_state', 'object_quat'), 'goal_quat']
    """

    def __init__(self, heuristic: HeuristicPlanner) -> None:
        super().__init__()
        self.heuristic = heuristic
        self.in_keys = [PLANNER_STATE_QUAT, keys.GOAL_QUAT]
        self.out_keys = list(heuristic.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        view = TensorDict({keys.OBJECT_QUAT_OBS: tensordict.get(PLANNER_STATE_QUAT)[:, -1],
                           keys.GOAL_QUAT: tensordict.get(keys.GOAL_QUAT)}, batch_size=tensordict.batch_size)  # fmt: skip
        self.heuristic(view)
        for key in self.out_keys:
            tensordict.set(key, view.get(key))
        return tensordict
