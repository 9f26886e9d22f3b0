"""Deployment: a deterministic, tensor-in/tensor-out hierarchy for ``torch.export`` at 20 Hz.

:class:`DeployablePolicy` wraps a :class:`~dexhier.modules.hierarchical.HierarchicalPolicy`:
``forward(*inputs)`` takes one tensor per key of ``input_keys`` (in that order), runs the
hierarchy with the planner's mode (argmax axis, mean residual) and returns one tensor per key
of ``output_keys``: ``"action"`` [B, 16], ``("plan", "axis")`` [B], then every recurrent window
for the next step (the ``("next", ...)`` keys of the planner, the skill and the estimator),
which the 20 Hz control loop feeds back as the corresponding inputs. The skill's z is no
such state: the program computes z_t from the current inputs before its planner runs. The last
input is ``"is_init"`` [B, 1] (bool): True on an episode's first step, where every window is
rebuilt from the current observation (STOP axes, zero residuals, the observed pose for the
estimator, the current depth embedding), so the loop may pass any placeholder state there.

Example:
    >>> import torch
    >>> from dexhier.modules.hierarchical import HierarchicalPolicy
    >>> from dexhier.modules.planner import make_planner_actor
    >>> from dexhier.modules.planner_inputs import PlannerConfig
    >>> from dexhier.modules.skill_teacher import make_teacher_skill
    >>> cfg = PlannerConfig(inputs="quat_diff")
    >>> deploy = DeployablePolicy(HierarchicalPolicy(make_planner_actor(cfg), make_teacher_skill(), config=cfg))
    >>> deploy.input_keys[:2], deploy.input_keys[-1]
    ([('history', 'object_pos_obs'), ('history', 'object_quat_obs')], 'is_init')
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from dexhier import keys
from dexhier.modules.hierarchical import HierarchicalPolicy
from dexhier.modules.recurrent import IS_INIT


class DeployablePolicy(nn.Module):
    """Tensor-level, deterministic hierarchy (see the module docstring).

    Args:
        policy: the trained :class:`HierarchicalPolicy` (shared, not copied).
    """

    def __init__(self, policy: HierarchicalPolicy):
        super().__init__()
        self.policy = policy.eval()
        recurrent = self._recurrent_keys(policy)
        self.input_keys = self._leaf_inputs(policy, recurrent)
        self.output_keys = [keys.ACTION, keys.PLAN_AXIS, *recurrent]

    @staticmethod
    def _recurrent_keys(policy: HierarchicalPolicy) -> list:
        """Every ``("next", ...)`` window the hierarchy, its skill and its estimator write."""
        parts = [policy, policy.skill, *([policy.estimator] if policy.estimator is not None else [])]
        return list(dict.fromkeys(k for m in parts for k in m.out_keys if isinstance(k, tuple) and k[0] == "next"))

    @staticmethod
    def _leaf_inputs(policy: HierarchicalPolicy, recurrent: list) -> list:
        inputs = list(policy.in_keys)  # its leaf inputs: what no stage of the hierarchy writes itself
        # The recurrent windows are inputs too (fed back from the previous step's outputs).
        state = [k[1:] if len(k) > 2 else k[1] for k in recurrent]
        return list(dict.fromkeys(inputs + [k for k in state if k not in inputs] + [IS_INIT]))

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        td = TensorDict(dict(zip(self.input_keys, inputs, strict=True)), batch_size=inputs[0].shape[:1])
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = self.policy(td)
        return tuple(out.get(k) for k in self.output_keys)


def export_policy(policy: HierarchicalPolicy, example: TensorDict) -> torch.export.ExportedProgram:
    """``torch.export`` the deterministic hierarchy on the example inputs in ``example``."""
    deploy = DeployablePolicy(policy)
    args = tuple(example.get(k) for k in deploy.input_keys)
    return torch.export.export(deploy, args, strict=False)


__all__ = ["DeployablePolicy", "export_policy"]
