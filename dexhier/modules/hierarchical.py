"""The hierarchy: skill latent → (estimator →) state source → planner → skill action → final action.

Per control step, on a TensorDict with batch ``[B]``:

1. Recurrent state is read (missing or ``"is_init"`` → reset): ``("history", "prev_plan",
   "axis")`` [B, K] (reset STOP) and ``("history", "prev_plan", "residual")`` [B, K, 16]
   (reset 0).
2. The frozen skill's latent half (``skill.latent``) writes ``("skill", "z")`` [B, 8], z_t, and
   whatever its action half needs (the student's ``("skill", "encoding")`` and depth-embedding
   window). It reads no ``"rot_axis"``, so z_t exists before the planner has chosen the axis.
3. Optional ``estimator`` writes ``("history", "estimate", ...)`` from z_t and the
   proprioception; ``state_source`` fills ``("history", "planner_state", ...)`` from noisy
   observations or estimates.
4. ``planner`` reads z_t (with skill feedback) and samples ``("plan", "axis")`` [B] and
   ``("plan", "residual")`` [B, 16].
5. The skill's action half (``skill.act``) runs with ``"rot_axis"`` set to the chosen axis (also
   written to ``("plan", "rot_axis")`` [B, 3]) and writes ``("skill", "action")``.
6. ``"action"`` [B, 16] = clamp(a_skill · 1[axis ≠ STOP] + a_res, -1, 1). **STOP** replaces the
   skill action by zero: with relative actions (target += a / 24) that holds the PD targets,
   so the hand keeps its grasp while the residual can still make small corrections.
7. Updated windows go to ``("next", ...)`` (see ``recurrent``): the past planner actions.
   Add :meth:`make_tensordict_primer` and ``InitTracker`` to the env.

The skill's parameters have ``requires_grad=False`` and it stays in eval mode even when
``.train()`` is called on the hierarchy. Train the planner with
``ClipPPOLoss(policy.planner, make_planner_critic(cfg), entropy_coeff=cfg.entropy_coeffs())``;
a critic that reads z on ``"next"`` needs the next observation's z there: the rollout's z_{t+1}
within the batch, and :meth:`skill_latent` on the next observation after its last step
(``dexhier.stages.planner.PlannerLearner`` fills it in before GAE).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from dexhier.modules.planner import make_planner_actor
    >>> from dexhier.modules.skill_teacher import TeacherConfig, make_teacher_skill
    >>> cfg = PlannerConfig()
    >>> policy = HierarchicalPolicy(make_planner_actor(cfg), make_teacher_skill(TeacherConfig()), config=cfg)
    >>> td = TensorDict({("history", "object_pos_obs"): torch.zeros(2, 6, 3),
    ...     ("history", "object_quat_obs"): torch.tensor([1.0, 0, 0, 0]).expand(2, 6, 4),
    ...     "goal_quat": torch.tensor([0.0, 1, 0, 0]).expand(2, 4),
    ...     ("history", "joint_pos"): torch.zeros(2, 3, 16),
    ...     ("history", "joint_target"): torch.zeros(2, 3, 16), "priv_info": torch.zeros(2, 9)}, [2])
    >>> policy(td)["action"].shape
    torch.Size([2, 16])
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.transforms import TensorDictPrimer
from torchrl.modules import ProbabilisticActor

from dexhier import keys
from dexhier.axes import STOP_INDEX, axis_index_to_vector
from dexhier.modules.planner import PlannerStateSource
from dexhier.modules.planner_inputs import (
    HIST_PREV_AXIS,
    HIST_PREV_RESIDUAL,
    PlannerConfig,
    PlannerFeatures,
)
from dexhier.modules.recurrent import (
    IS_INIT,
    make_window_primer,
    next_key,
    push_window,
    read_window,
)

SKILL_HALVES = ("latent", "act", "latent_in_keys", "latent_out_keys", "act_in_keys", "act_out_keys")


def combine_actions(skill_action: torch.Tensor, residual: torch.Tensor, axis: torch.Tensor) -> torch.Tensor:
    """clamp(a_skill · 1[axis ≠ STOP] + a_res, -1, 1) — the hierarchy's final action."""
    keep = (axis != STOP_INDEX).unsqueeze(-1).to(skill_action.dtype)
    return (skill_action * keep + residual).clamp(-1.0, 1.0)


class HierarchicalPolicy(TensorDictModuleBase):
    """Planner over a frozen axis-conditioned skill (see the module docstring).

    Args:
        planner: the planner actor from ``make_planner_actor(config)``.
        skill: a skill with two halves (``make_teacher_skill`` or ``StudentSkill``): ``latent(td)``
            writes ``("skill", "z")`` without reading ``"rot_axis"``, ``act(td)`` writes
            ``("skill", "action")`` from what ``latent`` wrote and ``"rot_axis"``; each declares
            its keys (``latent_in_keys``, ``latent_out_keys``, ``act_in_keys``,
            ``act_out_keys``). It is frozen here.
        config: the planner's :class:`PlannerConfig` (history length, residual switch).
        state_source: where the planner's object state comes from (default: the estimate when
            an ``estimator`` is given, else the noisy observation).
        estimator: optional ``StateEstimator``, run after the skill's latent half; the planner
            then reads its estimate (a ``"noisy"`` source beside an estimator is refused: it
            would run unread).
        skill_dtype: run the frozen skill under ``torch.autocast`` in this dtype
            (``torch.bfloat16`` or ``torch.float16``; None: full precision). Its outputs are cast
            back to float32, so specs, buffers and the planner's loss are unchanged; only the
            skill's own arithmetic is rounded. For rollouts of a trained skill, where the
            skill's CNN and transformer are most of the policy's time.
    """

    def __init__(
        self,
        planner: ProbabilisticActor,
        skill: TensorDictModuleBase,
        *,
        config: PlannerConfig,
        state_source: PlannerStateSource | None = None,
        estimator: TensorDictModuleBase | None = None,
        skill_dtype: torch.dtype | None = None,
    ):
        super().__init__()
        if skill_dtype not in (None, torch.bfloat16, torch.float16):
            raise ValueError(f"skill_dtype must be None, torch.bfloat16 or torch.float16, got {skill_dtype}")
        missing = [name for name in SKILL_HALVES if not hasattr(skill, name)]
        if missing:
            raise TypeError(f"the skill ({type(skill).__name__}) lacks {missing}: the hierarchy runs its latent "
                            "half before the planner and its action half after; pass make_teacher_skill(...) or "
                            "StudentSkill(...)")  # fmt: skip
        built_for = [m.config for m in planner.modules() if isinstance(m, PlannerFeatures)]
        if built_for and built_for[0] != config:
            # a shorter window here than the planner reads would be padded silently by last_steps
            raise ValueError(f"the planner was built for {built_for[0]} but config is {config}: pass the "
                             "PlannerConfig the planner was made with")
        self.skill_dtype = skill_dtype
        self.config = config
        self.planner = planner
        self.skill = skill.requires_grad_(False).eval()
        if state_source is None:
            state_source = PlannerStateSource(source="noisy" if estimator is None else "estimate")
        if estimator is not None and state_source.source != "estimate":
            raise ValueError(f"an estimator is given but state_source reads {state_source.source!r}: the estimate "
                             "would be computed and never read; drop state_source (or the estimator)")
        self.state_source = state_source
        self.estimator = estimator
        stages = [*([estimator] if estimator else []), self.state_source, planner, self.skill]
        self.in_keys = self._leaf_in_keys(stages, produced=self.skill.latent_out_keys)
        self.out_keys = list(dict.fromkeys([
            keys.ACTION, keys.PLAN_ROT_AXIS, *(k for m in stages for k in m.out_keys), *self._next_state_keys(),
        ]))  # fmt: skip

    @staticmethod
    def _leaf_in_keys(stages: list, *, produced: list) -> list:
        """What the caller must provide: every stage's inputs less what an earlier stage writes,
        listed in the order of ``stages``. ``produced``: the skill latent's outputs (it runs
        first, so they are no input of any stage); ``"rot_axis"`` is the planner's choice and
        ``"params"`` its distribution's own inputs."""
        produced, leaves = {keys.ROT_AXIS, "params", *produced}, []
        for module in stages:
            leaves += [k for k in module.in_keys if k not in produced and k not in leaves]
            produced.update(module.out_keys)
        return leaves

    def _next_state_keys(self) -> list:
        state = [HIST_PREV_AXIS] + ([HIST_PREV_RESIDUAL] if self.config.use_residual else [])
        return [next_key(k) for k in state]

    def train(self, mode: bool = True):
        super().train(mode)
        self.skill.eval()  # frozen: dropout/normalisation statistics never switch to training
        return self

    def _read_recurrent_state(self, td: TensorDictBase, ref: torch.Tensor) -> None:
        b, k, n = td.shape[0], self.config.history_steps, self.config.num_joints
        stop = torch.full((b,), STOP_INDEX, dtype=torch.int64, device=ref.device)
        read_window(td, HIST_PREV_AXIS, stop, k)
        if self.config.use_residual:
            read_window(td, HIST_PREV_RESIDUAL, ref.new_zeros(b, n), k)

    def _run_frozen(self, half, inputs: TensorDictBase, out_keys: list) -> TensorDictBase:
        """One half of the skill on ``inputs``, without gradients, in ``skill_dtype``; float32 out."""
        dtype = self.skill_dtype
        if dtype is None:
            with torch.no_grad():
                return half(inputs)
        device = next(self.skill.parameters()).device.type
        with torch.no_grad(), torch.autocast(device, dtype=dtype):
            out = half(inputs)
        for key in out_keys:  # back to float32: the env's specs and the buffers hold it
            value = out.get(key)
            if value.dtype == dtype:
                out.set(key, value.float())
        return out

    def skill_latent(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The frozen skill's latent half on ``tensordict`` [B] (which it leaves untouched).

        Returns a new TensorDict holding the skill's ``latent_out_keys``: ``("skill", "z")``
        [B, 8] and what the action half reads. On a batch's ``"next"`` observations it gives
        their z, for a critic that reads z there.
        """
        inputs = tensordict.select(*self.skill.latent_in_keys, IS_INIT, strict=False)
        out = self._run_frozen(self.skill.latent, inputs, self.skill.latent_out_keys)
        return out.select(*self.skill.latent_out_keys)

    def _skill_action(self, td: TensorDictBase, rot_axis: torch.Tensor) -> torch.Tensor:
        inputs = td.select(*self.skill.act_in_keys, strict=False).set(keys.ROT_AXIS, rot_axis)
        return self._run_frozen(self.skill.act, inputs, self.skill.act_out_keys).get(keys.SKILL_ACTION)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        td = tensordict
        self._read_recurrent_state(td, td.get(keys.GOAL_QUAT))
        td.update(self.skill_latent(td))  # z_t: before the planner, which reads it
        if self.estimator is not None:
            self.estimator(td)
        self.state_source(td)
        self.planner(td)
        axis = td.get(keys.PLAN_AXIS)
        residual = td.get(keys.PLAN_RESIDUAL, None)
        rot_axis = axis_index_to_vector(axis, dtype=td.get(keys.GOAL_QUAT).dtype)
        skill_action = self._skill_action(td, rot_axis)
        if residual is None:  # the "no residual" ablation
            residual = torch.zeros_like(skill_action)
        td.set(keys.SKILL_ACTION, skill_action)
        td.set(keys.PLAN_ROT_AXIS, rot_axis)
        td.set(keys.ACTION, combine_actions(skill_action, residual, axis))
        td.set(next_key(HIST_PREV_AXIS), push_window(td.get(HIST_PREV_AXIS), axis))
        if self.config.use_residual:
            td.set(next_key(HIST_PREV_RESIDUAL), push_window(td.get(HIST_PREV_RESIDUAL), residual))
        return td

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """Env transform creating the planner's recurrent keys (zeros) at reset."""
        k, n = self.config.history_steps, self.config.num_joints
        shapes = {HIST_PREV_AXIS: (k,)}
        if self.config.use_residual:
            shapes[HIST_PREV_RESIDUAL] = (k, n)
        return make_window_primer(shapes, dtypes={HIST_PREV_AXIS: torch.int64})
