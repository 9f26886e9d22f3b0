"""Recursive state estimator: a transformer over f_t = [θ_t, a_{t-1}, θ_t − a_{t-1}, ŝ_{t-1}, z_t].

Per step (batch ``[B]``, W = ``window``, K = ``pose_history``):

* in: ``"joint_pos"`` θ_t [B, 16], ``"joint_target"`` a_{t-1} [B, 16] (the targets the last
  action set), ``("skill", "z")`` [B, 8] (z_t, the skill feedback of this step: the hierarchy
  runs the skill's axis-free latent half first, see ``hierarchical``),
  recurrent state ``("estimate", "features")`` [B, W, 3·16 + 9 + 8] (f up to t-1) and
  ``("history", "estimate", "pose")`` [B, K, 7] (ŝ up to t-1: position 3 + quaternion 4), and
  for resets ``"object_pos_obs"`` / ``"object_quat_obs"``: a fresh episode (``"is_init"``) or a
  missing state starts from the noisy observation.
* out: ``("estimate", "object_pos")`` [B, 3], ``("estimate", "object_quat")`` [B, 4] (unit,
  predicted as a 6-D rotation), ``("history", "estimate", "object_pos" / "object_quat")``
  [B, K, 3/4] (the planner's input through ``PlannerStateSource(source="estimate")``), and the
  updated state under ``("next", ...)``.

ŝ enters f as position + 6-D rotation (9). The output is a correction of ŝ_{t-1}: position
delta and a delta rotation, so an untrained estimator holds the last estimate. Without skill
feedback (``use_skill_feedback=False``: the estimator of a flat policy, the from-scratch
baseline, which has no skill) f has no z and ``("skill", "z")`` is not read.
:class:`EstimateFedActor` runs such an estimator before a flat actor and feeds it the estimates.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> est = StateEstimator(EstimatorConfig())
    >>> td = TensorDict({"joint_pos": torch.zeros(2, 16), "joint_target": torch.zeros(2, 16),
    ...     ("skill", "z"): torch.zeros(2, 8), "object_pos_obs": torch.zeros(2, 3),
    ...     "object_quat_obs": torch.tensor([1.0, 0, 0, 0]).expand(2, 4)}, [2])
    >>> est(td)["history", "estimate", "object_quat"].shape
    torch.Size([2, 6, 4])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.transforms import TensorDictPrimer

from dexhier import keys
from dexhier.modules.recurrent import make_window_primer, next_key, push_window, read_window
from dexhier.modules.transformer import SequenceEncoder
from dexhier.rotations import quat_multiply, quat_normalize, quat_to_rot6d, rot6d_to_quat

FEATURE_WINDOW = ("estimate", "features")
POSE_HISTORY = ("history", "estimate", "pose")


@dataclass
class EstimatorConfig:
    """Estimator sizes.

    Args:
        num_joints: hand joints (16). latent_dim: width of z (8).
        window: W, steps of f the transformer sees.
        pose_history: K, past estimates kept for the planner (its ``history_steps``, 6).
        d_model, num_heads, num_layers, ff_dim: transformer sizes.
        use_skill_feedback: f_t ends with the skill's z_t (off for a policy without a skill).
    """

    num_joints: int = 16
    latent_dim: int = 8
    window: int = 16
    pose_history: int = 6
    d_model: int = 64
    num_heads: int = 4
    num_layers: int = 2
    ff_dim: int = 128
    use_skill_feedback: bool = True

    def __post_init__(self):
        for name in ("num_joints", "latent_dim", "window", "pose_history", "d_model", "num_heads", "num_layers",
                     "ff_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"EstimatorConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.d_model % self.num_heads:
            raise ValueError(f"EstimatorConfig.d_model={self.d_model} must divide by num_heads={self.num_heads}")

    @property
    def feature_dim(self) -> int:
        return 3 * self.num_joints + 9 + (self.latent_dim if self.use_skill_feedback else 0)


class StateEstimator(TensorDictModuleBase):
    """Recursive pose estimator (see the module docstring for keys and shapes).

    Args:
        config: an :class:`EstimatorConfig`.
    """

    def __init__(self, config: EstimatorConfig):
        super().__init__()
        self.config = config
        self.in_keys = [keys.JOINT_POS, keys.JOINT_TARGET, *([keys.SKILL_Z] if config.use_skill_feedback else []),
                        FEATURE_WINDOW, POSE_HISTORY, keys.OBJECT_POS_OBS, keys.OBJECT_QUAT_OBS]  # fmt: skip
        self.out_keys = [keys.ESTIMATE_POS, keys.ESTIMATE_QUAT, keys.history_key(keys.ESTIMATE_POS),
                         keys.history_key(keys.ESTIMATE_QUAT), next_key(FEATURE_WINDOW), next_key(POSE_HISTORY)]  # fmt: skip
        self.encoder = SequenceEncoder(
            in_dim=config.feature_dim, max_steps=config.window, d_model=config.d_model,
            num_heads=config.num_heads, num_layers=config.num_layers, ff_dim=config.ff_dim,
        )  # fmt: skip
        self.head = nn.Linear(config.d_model, 3 + 6)
        # Zero output = (no position change, identity rotation delta): hold the last estimate.
        nn.init.zeros_(self.head.weight)
        with torch.no_grad():
            self.head.bias.copy_(torch.tensor([0, 0, 0, 1.0, 0, 0, 0, 1.0, 0]))

    def step(self, features: torch.Tensor, last_pose: torch.Tensor) -> torch.Tensor:
        """Tensor-level step: f window [B, W, F], ŝ_{t-1} [B, 7] → ŝ_t [B, 7]."""
        out = self.head(self.encoder(features))
        quat = quat_normalize(quat_multiply(rot6d_to_quat(out[..., 3:]), last_pose[..., 3:]))
        return torch.cat([last_pose[..., :3] + out[..., :3], quat], dim=-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.config
        theta, target = tensordict.get(keys.JOINT_POS), tensordict.get(keys.JOINT_TARGET)
        observed = torch.cat([tensordict.get(keys.OBJECT_POS_OBS), quat_normalize(tensordict.get(keys.OBJECT_QUAT_OBS))], -1)
        poses = read_window(tensordict, POSE_HISTORY, observed, cfg.pose_history)
        last = poses[:, -1]
        parts = [theta, target, theta - target, last[..., :3], quat_to_rot6d(last[..., 3:])]
        if cfg.use_skill_feedback:
            parts.append(tensordict.get(keys.SKILL_Z))
        f_t = torch.cat(parts, dim=-1)
        window = push_window(read_window(tensordict, FEATURE_WINDOW, f_t, cfg.window), f_t)
        pose = self.step(window, last)
        history = push_window(poses, pose)
        tensordict.set(keys.ESTIMATE_POS, pose[..., :3])
        tensordict.set(keys.ESTIMATE_QUAT, pose[..., 3:])
        tensordict.set(keys.history_key(keys.ESTIMATE_POS), history[..., :3])
        tensordict.set(keys.history_key(keys.ESTIMATE_QUAT), history[..., 3:])
        tensordict.set(next_key(FEATURE_WINDOW), window)
        tensordict.set(next_key(POSE_HISTORY), history)
        return tensordict

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """Env transform creating the estimator's recurrent keys (zeros) at reset."""
        cfg = self.config
        return make_window_primer({FEATURE_WINDOW: (cfg.window, cfg.feature_dim), POSE_HISTORY: (cfg.pose_history, 7)})


# A flat actor's noisy pose history -> the estimator's history that replaces it.
ESTIMATE_FOR_OBS = {
    keys.history_key(keys.OBJECT_POS_OBS): keys.history_key(keys.ESTIMATE_POS),
    keys.history_key(keys.OBJECT_QUAT_OBS): keys.history_key(keys.ESTIMATE_QUAT),
}


class EstimateFedActor(TensorDictModuleBase):
    """A flat actor that reads the estimator's pose histories instead of the noisy ones.

    Per step the estimator writes its outputs and its ``("next", ...)`` state, and the actor
    runs on a view of the TensorDict in which ``("history", "object_pos_obs" /
    "object_quat_obs")`` [B, K, 3/4] hold ``("history", "estimate", "object_pos" /
    "object_quat")``. The actor's outputs (``"action"``, …) are copied back; the env's own
    histories are left as they are. in_keys: the estimator's and the actor's; out_keys: theirs.

    Args:
        estimator: a ``StateEstimator`` without skill feedback (``use_skill_feedback=False``);
            one that reads the skill's z is refused: a flat policy has none to give it.
        actor: the flat actor (``make_from_scratch_actor``), reading K ≤ the estimator's
            ``pose_history`` steps of pose history.
        history_steps: K, the actor's history length.

    Example:
        >>> from dexhier.modules import FromScratchConfig, make_from_scratch_actor
        >>> est = StateEstimator(EstimatorConfig(use_skill_feedback=False))
        >>> fed = EstimateFedActor(est, make_from_scratch_actor(FromScratchConfig(use_depth=False)), history_steps=6)
        >>> ("skill", "z") in fed.in_keys, "action" in fed.out_keys
        (False, True)
    """

    def __init__(self, estimator: StateEstimator, actor: TensorDictModuleBase, *, history_steps: int) -> None:
        super().__init__()
        if estimator.config.use_skill_feedback:
            raise ValueError("this estimator reads the skill's z, which a flat policy does not have: train the "
                             "baseline's own estimator (train_estimator.py planner_checkpoint=null "
                             "baseline_checkpoint=<train_baseline checkpoint>)")
        if history_steps > estimator.config.pose_history:
            raise ValueError(f"the actor reads {history_steps} steps of pose history but the estimator keeps "
                             f"{estimator.config.pose_history} (model.estimator.pose_history)")
        self.estimator, self.actor = estimator, actor
        self.in_keys = list(dict.fromkeys([*estimator.in_keys, *actor.in_keys]))
        self.out_keys = list(dict.fromkeys([*estimator.out_keys, *actor.out_keys]))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.estimator(tensordict)
        view = tensordict.select(*self.actor.in_keys, strict=False)
        for obs_key, est_key in ESTIMATE_FOR_OBS.items():
            view.set(obs_key, tensordict.get(est_key))
        self.actor(view)
        for key in self.actor.out_keys:
            if key in view.keys(include_nested=True):
                tensordict.set(key, view.get(key))
        return tensordict

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """The estimator's recurrent keys (add it to the env)."""
        return self.estimator.make_tensordict_primer()
