"""Turn a deterministic module (a skill, the baseline) into a Gaussian PPO actor over the flat ``"action"``.

The skill writes its mean to ``("skill", "action")``; a learned, state-independent std is
written to ``("skill", "scale")`` and the actor samples ``"action"`` [B, 16] with
``"action_log_prob"`` [B]. Under ``ExplorationType.DETERMINISTIC`` the action is the mean.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from dexhier.modules.skill_teacher import TeacherConfig, make_teacher_skill
    >>> actor = make_skill_ppo_actor(make_teacher_skill(TeacherConfig()))
    >>> td = TensorDict({("history", "joint_pos"): torch.zeros(2, 3, 16),
    ...     ("history", "joint_target"): torch.zeros(2, 3, 16), "rot_axis": torch.zeros(2, 3),
    ...     "priv_info": torch.zeros(2, 9)}, [2])
    >>> actor(td)["action"].shape
    torch.Size([2, 16])
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from tensordict.utils import NestedKey
from torchrl.modules import ProbabilisticActor

from dexhier import keys
from dexhier.modules.gaussian import IndependentNormal, LearnedScale


def make_skill_ppo_actor(
    skill: TensorDictModuleBase,
    *,
    action_dim: int = 16,
    init_std: float = 1.0,
    loc_key: NestedKey = keys.SKILL_ACTION,
    scale_key: NestedKey = keys.SKILL_SCALE,
) -> ProbabilisticActor:
    """Wrap ``skill`` (writes ``("skill", "action")``) as a stochastic actor on ``"action"``.

    Args:
        skill: a module writing ``("skill", "action")`` [B, action_dim].
        action_dim: width of the action.
        init_std: initial exploration standard deviation.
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
