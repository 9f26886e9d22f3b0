"""Stage 2 (estimated state) for the policies that were not built around the estimator.

* :class:`PlannerStateHeuristic` lets the learning-free ``HeuristicPlanner`` read the state the
  hierarchy's ``PlannerStateSource`` selected (the last step of ``("history", "planner_state",
  "object_quat")``): the noisy pose in stage 1, the estimator's output in stage 2.
* :class:`EstimateFedActor` runs a ``StateEstimator`` before a flat actor (the from-scratch
  baseline) and hands the actor the estimated pose histories in place of the noisy ones. The
  estimator is the baseline's own (no skill feedback: a flat policy has no z), trained on the
  baseline's rollouts by ``train_estimator.py baseline_checkpoint=...``.
"""

from __future__ import annotations

from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.transforms import TensorDictPrimer

from dexhier import keys
from dexhier.modules import HeuristicPlanner, StateEstimator
from dexhier.modules.planner_inputs import HIST_STATE_QUAT

# The flat actor's noisy pose history -> the estimator's history that replaces it.
ESTIMATE_FOR_OBS = {
    keys.history_key(keys.OBJECT_POS_OBS): keys.history_key(keys.ESTIMATE_POS),
    keys.history_key(keys.OBJECT_QUAT_OBS): keys.history_key(keys.ESTIMATE_QUAT),
}


class PlannerStateHeuristic(TensorDictModuleBase):
    """``HeuristicPlanner`` on the planner state chosen by the hierarchy's state source.

    Reads ``("history", "planner_state", "object_quat")`` [B, K, 4] (its last step) and
    ``"goal_quat"`` [B, 4]; writes ``("plan", "axis")`` [B] and ``("plan", "residual")`` [B, 16].
    The env's ``"object_quat_obs"`` is left untouched.

    Args:
        heuristic: the planner to drive.
    """

    def __init__(self, heuristic: HeuristicPlanner) -> None:
        super().__init__()
        self.heuristic = heuristic
        self.in_keys = [HIST_STATE_QUAT, keys.GOAL_QUAT]
        self.out_keys = list(heuristic.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        view = TensorDict({keys.OBJECT_QUAT_OBS: tensordict.get(HIST_STATE_QUAT)[:, -1],
                           keys.GOAL_QUAT: tensordict.get(keys.GOAL_QUAT)}, batch_size=tensordict.batch_size)  # fmt: skip
        self.heuristic(view)
        for key in self.out_keys:
            tensordict.set(key, view.get(key))
        return tensordict


class EstimateFedActor(TensorDictModuleBase):
    """A flat actor that reads the estimator's pose histories instead of the noisy ones.

    Per step the estimator writes its outputs and its ``("next", ...)`` state, and the actor
    runs on a view of the TensorDict in which ``("history", "object_pos_obs" /
    "object_quat_obs")`` hold ``("history", "estimate", "object_pos" / "object_quat")``. The
    actor's outputs (``"action"``, …) are copied back.

    Args:
        estimator: a ``StateEstimator`` without skill feedback (``use_skill_feedback=False``);
            one that reads the skill's z is refused: a flat policy has none to give it.
        actor: the flat actor (``make_from_scratch_actor``), reading K ≤ the estimator's
            ``pose_history`` steps of pose history.
        history_steps: K, the actor's history length.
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
