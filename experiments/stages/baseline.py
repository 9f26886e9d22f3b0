"""The from-scratch baseline: one flat PPO policy on the reorientation env (no skill).

Its reward is the goal reward plus the rotation skill's penalty terms (``env.w_linvel``,
``w_pose``, ``w_torque``, ``w_work``: the paper trains it with "similar reward and penalty
terms"; the planner's env leaves them 0, its skill brings the smoothness).

Config sections: ``env``, ``model.baseline`` (``FromScratchConfig`` fields, ``depth`` omitted),
``ppo``. Saved modules: ``actor``, ``critic``; ``extra["baseline_spec"]``.
"""

from __future__ import annotations

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from dexhier.config import dataclass_from
from dexhier.modules import FromScratchConfig, FromScratchNet, build_mlp, make_from_scratch_actor
from dexhier.modules.baselines import BASELINE_LOC
from dexhier.objectives import PPOConfig, PPOLearner
from dexhier.training import StageParts
from stages.hierarchy import reorient_env, spec_options


class BaselineCritic(TensorDictModuleBase):
    """Value of the baseline's observation: ``FromScratchNet`` features → MLP → ``"state_value"``.

    Accepts any batch shape (collected ``[N, T]`` data is flattened for the network).

    Args:
        config: the baseline's :class:`FromScratchConfig`.
    """

    def __init__(self, config: FromScratchConfig) -> None:
        super().__init__()
        self.net = FromScratchNet(config)
        self.net.mlp = build_mlp(config.input_dim, config.hidden, 1, activation=config.activation)
        self.in_keys, self.out_keys = list(self.net.in_keys), ["state_value"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        flat = tensordict.select(*self.in_keys).reshape(-1)
        value = self.net(flat).get(BASELINE_LOC)
        tensordict.set("state_value", value.reshape(*tensordict.shape, 1))
        return tensordict


def baseline_config(options) -> FromScratchConfig:
    return dataclass_from(FromScratchConfig, options)


def build_baseline_stage(cfg: DictConfig, device: torch.device) -> StageParts:
    net_cfg = baseline_config(cfg.model.baseline)
    env = reorient_env(cfg.env, device=device, seed=int(cfg.seed), joint_history=net_cfg.history_steps,
                       object_history=net_cfg.history_steps, uses_depth=net_cfg.use_depth,
                       consumer="the from-scratch baseline")  # fmt: skip
    actor = make_from_scratch_actor(net_cfg).to(device)
    critic = BaselineCritic(net_cfg).to(device)
    ppo = dataclass_from(PPOConfig, cfg.ppo)
    learner = PPOLearner(actor, critic, config=ppo, frames_per_batch=int(cfg.env.num_worlds) * int(cfg.horizon),
                         device=device)  # fmt: skip
    return StageParts(env=env, policy=actor, learner=learner, modules={"actor": actor, "critic": critic},
                      extra={"baseline_spec": spec_options(cfg.model.baseline)})
