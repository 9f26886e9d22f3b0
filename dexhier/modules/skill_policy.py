"""A skill run as a policy over the flat ``"action"``: stochastic for PPO, or deterministic.

:func:`make_skill_ppo_actor` turns a deterministic module (a skill, the baseline) into a
Gaussian PPO actor: the skill writes its mean to ``("skill", "action")``, a learned,
state-independent std is written to ``("skill", "scale")`` and the actor samples ``"action"``
[B, 16] with ``"action_log_prob"`` [B]. Under ``ExplorationType.DETERMINISTIC`` the action is
the mean. :class:`SkillAsPolicy` applies a skill's own action, clamped to the action bounds
(the rollouts of distillation and of the skill evaluation). :class:`HoldSkill` is the reference
that does nothing: its zero action keeps the joint targets where the grasp put them.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from dexhier.modules.skill_teacher import TeacherConfig, make_teacher_skill
    >>> actor = make_skill_ppo_actor(make_teacher_skill(TeacherConfig()), init_std=1.0)
    >>> td = TensorDict({("history", "joint_pos"): torch.zeros(2, 3, 16),
    ...     ("history", "joint_target"): torch.zeros(2, 3, 16), "rot_axis": torch.zeros(2, 3),
    ...     "priv_info": torch.zeros(2, 9)}, [2])
    >>> actor(td)["action"].shape
    torch.Size([2, 16])
    >>> SkillAsPolicy(make_teacher_skill(TeacherConfig()))(td)["action"].abs().max() <= 1
    tensor(True)
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from tensordict.utils import NestedKey
from torchrl.modules import ProbabilisticActor

from dexhier import keys
from dexhier.modules.gaussian import IndependentNormal, LearnedScale


def make_skill_ppo_actor(
    skill: TensorDictModuleBase,
    *,
    init_std: float,
    action_dim: int = 16,
    loc_key: NestedKey = keys.SKILL_ACTION,
    scale_key: NestedKey = keys.SKILL_SCALE,
) -> ProbabilisticActor:
    """Wrap ``skill`` (writes ``("skill", "action")``) as a stochastic actor on ``"action"``.

    Args:
        skill: a module writing ``("skill", "action")`` [B, action_dim].
        init_std: initial exploration standard deviation.
        action_dim: width of the action.
        loc_key, scale_key: where the mean is read and the std written (the baseline uses its
            own namespace).
    """
    scale = TensorDictModule(
        LearnedScale(action_dim, init_std=init_std),
        in_keys=[loc_key],
        out_keys=[scale_key],
    )
    return ProbabilisticActor(
        TensorDictSequential(skill, scale),
        in_keys={"loc": loc_key, "scale": scale_key},
        out_keys=[keys.ACTION],
        distribution_class=IndependentNormal,
        return_log_prob=True,
    )


class SkillAsPolicy(TensorDictModuleBase):
    """Runs a skill and applies its deterministic action: ``"action"`` = clamp(a_skill, -1, 1).

    in_keys: the skill's; out_keys: the skill's and ``"action"`` [B, 16].

    Args:
        skill: writes ``("skill", "action")`` [B, 16].
    """

    def __init__(self, skill: TensorDictModuleBase) -> None:
        super().__init__()
        self.skill = skill
        self.in_keys, self.out_keys = list(skill.in_keys), [*skill.out_keys, keys.ACTION]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.skill(tensordict)
        tensordict.set(keys.ACTION, tensordict.get(keys.SKILL_ACTION).clamp(-1.0, 1.0))
        return tensordict


class HoldSkill(TensorDictModuleBase):
    """The zero-action reference skill: ``("skill", "action")`` = 0, so the env's joint targets
    (moved by ``action * action_scale`` per step) stay at the episode's grasp.

    It measures how long the grasps hold on their own under the env's randomization and pushes,
    the bar a trained skill's hold is read against.

    in_keys: ``"joint_pos"`` [B, 16] (for the batch shape and device); out_keys:
    ``("skill", "action")`` [B, 16].
    """

    def __init__(self) -> None:
        super().__init__()
        self.in_keys, self.out_keys = [keys.JOINT_POS], [keys.SKILL_ACTION]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(keys.SKILL_ACTION, torch.zeros_like(tensordict.get(keys.JOINT_POS)))
        return tensordict
