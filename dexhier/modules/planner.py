"""The planner: one PPO actor over a composite (7-way axis × 16-D residual) distribution.

``make_planner_actor(cfg)`` returns a ``ProbabilisticActor`` that builds ``("plan", "obs")``
(``planner_inputs``), runs a 3-layer ELU MLP and samples

* ``("plan", "axis")`` [B] int64 in 0..6 (``axes.PLAN_AXIS_NAMES``) with
  ``("plan", "axis_log_prob")`` [B],
* ``("plan", "residual")`` [B, 16] with ``("plan", "residual_log_prob")`` [B]
  (absent when ``use_residual=False``).

``ClipPPOLoss`` clips the joint ratio of both heads; pass ``entropy_coeff=cfg.entropy_coeffs()``
so each head has its own weight (keys ``("plan", "axis_entropy")``,
``("plan", "residual_entropy")``). Call ``set_composite_lp_aggregate(False).set()`` before
building the actor and the loss (the builder does it, so log-probs stay per head).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> cfg = PlannerConfig(inputs="quat_diff", use_skill_feedback=False)
    >>> actor = make_planner_actor(cfg)
    >>> td = TensorDict({("history", "planner_state", "object_quat"): torch.tensor([[[1.0, 0, 0, 0]]]),
    ...     "goal_quat": torch.tensor([[0.0, 1, 0, 0]])}, [1])
    >>> out = actor(td)
    >>> out["plan", "axis"].shape, out["plan", "residual"].shape
    (torch.Size([1]), torch.Size([1, 16]))
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import (
    CompositeDistribution,
    TensorDictModule,
    TensorDictModuleBase,
    TensorDictSequential,
    set_composite_lp_aggregate,
)
from torch import nn
from torchrl.modules import ProbabilisticActor

from dexhier import keys
from dexhier.axes import NUM_PLAN_AXES
from dexhier.modules.categorical import SyncFreeCategorical
from dexhier.modules.gaussian import IndependentNormal, LearnedScale
from dexhier.modules.networks import build_mlp
from dexhier.modules.planner_inputs import (
    HIST_STATE_POS,
    HIST_STATE_QUAT,
    PlannerConfig,
    PlannerFeatures,
)

AXIS_PARAMS = ("params", "plan", "axis", "logits")
RESIDUAL_PARAMS = (("params", "plan", "residual", "loc"), ("params", "plan", "residual", "scale"))


class PlannerNet(nn.Module):
    """MLP from ``o_plan`` to axis logits [B, 7] (+ residual loc, scale [B, 16] each).

    Args:
        config: a :class:`~dexhier.modules.planner_inputs.PlannerConfig`.
    """

    def __init__(self, config: PlannerConfig):
        super().__init__()
        self.use_residual = config.use_residual
        out_dim = NUM_PLAN_AXES + (config.num_joints if config.use_residual else 0)
        self.mlp = build_mlp(config.input_dim, config.hidden, out_dim, activation=config.activation)
        if config.use_residual:
            self.residual_scale = LearnedScale(config.num_joints, init_std=config.residual_init_std)
            # Start with a near-zero residual so the frozen skill drives the hand at first.
            nn.init.zeros_(self.mlp[-1].weight[NUM_PLAN_AXES:])
            nn.init.zeros_(self.mlp[-1].bias[NUM_PLAN_AXES:])

    def forward(self, obs: torch.Tensor):
        out = self.mlp(obs)
        logits = out[..., :NUM_PLAN_AXES]
        if not self.use_residual:
            return logits
        loc = out[..., NUM_PLAN_AXES:]
        return logits, loc, self.residual_scale(loc)


def make_planner_actor(config: PlannerConfig | None = None) -> ProbabilisticActor:
    """The planner's PPO actor (see the module docstring for keys and shapes)."""
    config = config or PlannerConfig()
    set_composite_lp_aggregate(False).set()
    out_keys = [AXIS_PARAMS, *RESIDUAL_PARAMS] if config.use_residual else [AXIS_PARAMS]
    net = TensorDictModule(PlannerNet(config), in_keys=[keys.PLAN_OBS], out_keys=out_keys)
    distribution_map = {keys.PLAN_AXIS: SyncFreeCategorical}
    if config.use_residual:
        distribution_map[keys.PLAN_RESIDUAL] = IndependentNormal
    return ProbabilisticActor(
        TensorDictSequential(PlannerFeatures(config), net),
        in_keys=["params"],
        out_keys=list(distribution_map),
        distribution_class=CompositeDistribution,
        distribution_kwargs={
            "distribution_map": distribution_map,
            "name_map": {key: key for key in distribution_map},
        },
        return_log_prob=True,
    )


def make_planner_critic(config: PlannerConfig | None = None) -> TensorDictSequential:
    """Value network on the planner's inputs; writes ``"state_value"`` [B, 1]."""
    config = config or PlannerConfig()
    mlp = build_mlp(config.input_dim, config.hidden, 1, activation=config.activation)
    return TensorDictSequential(
        PlannerFeatures(config),
        TensorDictModule(mlp, in_keys=[keys.PLAN_OBS], out_keys=[keys.STATE_VALUE]),
    )


PLANNER_STATE_SOURCES = {
    "noisy": (keys.history_key(keys.OBJECT_POS_OBS), keys.history_key(keys.OBJECT_QUAT_OBS)),
    "estimate": (keys.history_key(keys.ESTIMATE_POS), keys.history_key(keys.ESTIMATE_QUAT)),
}


class PlannerStateSource(TensorDictModuleBase):
    """Selects where the planner's object state comes from: noisy observations or estimates.

    Copies ``("history", "object_pos_obs")`` / ``("history", "object_quat_obs")`` [B, K, 3/4]
    (``source="noisy"``, from env ``CatFrames``) or ``("history", "estimate", "object_pos")`` /
    ``("history", "estimate", "object_quat")`` (``source="estimate"``, written by
    ``StateEstimator``) to ``("history", "planner_state", "object_pos" / "object_quat")``.
    Switch at run time with :meth:`use`.

    Args:
        source: ``"noisy"`` or ``"estimate"``.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> td = TensorDict({("history", "object_pos_obs"): torch.zeros(1, 6, 3),
        ...     ("history", "object_quat_obs"): torch.ones(1, 6, 4)}, [1])
        >>> PlannerStateSource(source="noisy")(td)["history", "planner_state", "object_quat"].shape
        torch.Size([1, 6, 4])
    """

    def __init__(self, *, source: str = "noisy"):
        super().__init__()
        self.out_keys = [HIST_STATE_POS, HIST_STATE_QUAT]
        self.use(source)

    def use(self, source: str) -> None:
        """Switch the source (``"noisy"`` or ``"estimate"``)."""
        if source not in PLANNER_STATE_SOURCES:
            raise ValueError(f"source={source!r}; choose one of {sorted(PLANNER_STATE_SOURCES)}")
        self.source = source
        self.in_keys = list(PLANNER_STATE_SOURCES[source])

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for src, dst in zip(self.in_keys, self.out_keys, strict=True):
            tensordict.set(dst, tensordict.get(src))
        return tensordict
