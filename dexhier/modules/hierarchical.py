"""The hierarchy: (estimator →) state source → planner → frozen skill → final action.

Per control step, on a TensorDict with batch ``[B]``:

1. Recurrent state is read (missing or ``"is_init"`` → reset): ``("history", "prev_plan",
   "axis")`` [B, K] (reset STOP), ``("history", "prev_plan", "residual")`` [B, K, 16] (reset 0),
   ``("prev_skill", "z")`` [B, 8] (reset 0), the skill feedback z_{t-1}: the skill runs after
   the planner, so the latent of the previous step is what the planner can see; it describes
   slowly varying object physics, so z_{t-1} ≈ z_t.
2. Optional ``estimator`` writes ``("history", "estimate", ...)``; ``state_source`` fills
   ``("history", "planner_state", ...)`` from noisy observations or estimates.
3. ``planner`` samples ``("plan", "axis")`` [B] and ``("plan", "residual")`` [B, 16].
4. The frozen skill runs with ``"rot_axis"`` set to the chosen axis (also written to
   ``("plan", "rot_axis")`` [B, 3]) and writes ``("skill", "action")``, ``("skill", "z")``.
5. ``"action"`` [B, 16] = clamp(a_skill · 1[axis ≠ STOP] + a_res, -1, 1). **STOP** replaces the
   skill action by zero: with relative actions (target += a / 24) that holds the PD targets,
   so the hand keeps its grasp while the residual can still make small corrections.
6. Updated windows go to ``("next", ...)`` (see ``recurrent``): the past planner actions and
   ``("next", "prev_skill", "z")``. Add :meth:`make_tensordict_primer` and ``InitTracker``
   to the env.

The skill's parameters have ``requires_grad=False`` and it stays in eval mode even when
``.train()`` is called on the hierarchy. Train the planner with
``ClipPPOLoss(policy.planner, make_planner_critic(cfg), entropy_coeff=cfg.entropy_coeffs())``.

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

from dexhier.modules import keys
from dexhier.modules.axes import STOP_INDEX, axis_index_to_vector
from dexhier.modules.planner import PlannerStateSource
from dexhier.modules.planner_inputs import (
    HIST_PREV_AXIS,
    HIST_PREV_RESIDUAL,
    PREV_SKILL_Z,
    PlannerConfig,
    PlannerFeatures,
)
from dexhier.modules.recurrent import (
    IS_INIT,
    make_window_primer,
    next_key,
    push_window,
    read_state,
    read_window,
)


def combine_actions(skill_action: torch.Tensor, residual: torch.Tensor, axis: torch.Tensor) -> torch.Tensor:
    """clamp(a_skill · 1[axis ≠ STOP] + a_res, -1, 1) — the hierarchy's final action."""
    keep = (axis != STOP_INDEX).unsqueeze(-1).to(skill_action.dtype)
    return (skill_action * keep + residual).clamp(-1.0, 1.0)


class HierarchicalPolicy(TensorDictModuleBase):
    """Planner over a frozen axis-conditioned skill (see the module docstring).

    Args:
        planner: the planner actor from ``make_planner_actor(config)``.
        skill: a skill module reading ``"rot_axis"`` and writing ``("skill", "action")`` and
            ``("skill", "z")`` (``make_teacher_skill`` or ``StudentSkill``); it is frozen here.
        config: the planner's :class:`PlannerConfig` (history length, residual switch).
        state_source: where the planner's object state comes from (default: the estimate when
            an ``estimator`` is given, else the noisy observation).
        estimator: optional ``StateEstimator`` run first; the planner then reads its estimate
            (a ``"noisy"`` source beside an estimator is refused: it would run unread).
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
        self.in_keys = self._leaf_in_keys(stages)
        self.out_keys = list(dict.fromkeys([
            keys.ACTION, keys.PLAN_ROT_AXIS, *(k for m in stages for k in m.out_keys), *self._next_state_keys(),
        ]))  # fmt: skip

    @staticmethod
    def _leaf_in_keys(stages: list) -> list:
        """What the caller must provide: every stage's inputs less what an earlier stage writes.
        ``"rot_axis"`` is the planner's choice and ``"params"`` its distribution's own inputs."""
        produced, leaves = {keys.ROT_AXIS, "params"}, []
        for module in stages:
            leaves += [k for k in module.in_keys if k not in produced and k not in leaves]
            produced.update(module.out_keys)
        return leaves

    def _next_state_keys(self) -> list:
        state = [HIST_PREV_AXIS, PREV_SKILL_Z] + ([HIST_PREV_RESIDUAL] if self.config.use_residual else [])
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
        read_state(td, PREV_SKILL_Z, ref.new_zeros(b, self.config.latent_dim))

    def _run_skill(self, td: TensorDictBase, rot_axis: torch.Tensor) -> TensorDictBase:
        skill_td = td.select(*self.skill.in_keys, IS_INIT, strict=False)
        skill_td.set(keys.ROT_AXIS, rot_axis)
        dtype = self.skill_dtype
        if dtype is None:
            with torch.no_grad():
                return self.skill(skill_td)
        with torch.no_grad(), torch.autocast(rot_axis.device.type, dtype=dtype):
            out = self.skill(skill_td)
        for key in self.skill.out_keys:  # back to float32: the env's specs and the buffers hold it
            value = out.get(key)
            if value.dtype == dtype:
                out.set(key, value.float())
        return out

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        td = tensordict
        self._read_recurrent_state(td, td.get(keys.GOAL_QUAT))
        if self.estimator is not None:
            self.estimator(td)
        self.state_source(td)
        self.planner(td)
        axis = td.get(keys.PLAN_AXIS)
        residual = td.get(keys.PLAN_RESIDUAL, None)
        rot_axis = axis_index_to_vector(axis, dtype=td.get(keys.GOAL_QUAT).dtype)
        skill_out = self._run_skill(td, rot_axis)
        for key in self.skill.out_keys:
            td.set(key, skill_out.get(key))
        skill_action = td.get(keys.SKILL_ACTION)
        if residual is None:  # the "no residual" ablation
            residual = torch.zeros_like(skill_action)
        td.set(keys.PLAN_ROT_AXIS, rot_axis)
        td.set(keys.ACTION, combine_actions(skill_action, residual, axis))
        td.set(next_key(HIST_PREV_AXIS), push_window(td.get(HIST_PREV_AXIS), axis))
        if self.config.use_residual:
            td.set(next_key(HIST_PREV_RESIDUAL), push_window(td.get(HIST_PREV_RESIDUAL), residual))
        td.set(next_key(PREV_SKILL_Z), td.get(keys.SKILL_Z))
        return td

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """Env transform creating the planner's recurrent keys (zeros) at reset."""
        k, n = self.config.history_steps, self.config.num_joints
        shapes = {HIST_PREV_AXIS: (k,), PREV_SKILL_Z: (self.config.latent_dim,)}
        if self.config.use_residual:
            shapes[HIST_PREV_RESIDUAL] = (k, n)
        return make_window_primer(shapes, dtypes={HIST_PREV_AXIS: torch.int64})
