"""Planner, hierarchy, PPO loss, ablation widths, export, estimator and baselines."""

from __future__ import annotations

import math

import pytest
import torch
from helpers.obs import synthetic_obs
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from dexhier.axes import STOP_INDEX
from dexhier.modules import (
    PLANNER_INPUT_SETS,
    DeployablePolicy,
    EstimatorConfig,
    HeuristicPlanner,
    HierarchicalPolicy,
    PlannerConfig,
    PlannerFeatures,
    PlannerStateSource,
    StateEstimator,
    StudentConfig,
    StudentSkill,
    export_policy,
    make_from_scratch_actor,
    make_planner_actor,
    make_planner_critic,
    make_teacher_skill,
)
from dexhier.rotations import axis_angle_to_quat

SMALL = dict(hidden=(64, 64, 64))


def make_policy(cfg=None, **kw):
    cfg = cfg or PlannerConfig(**SMALL)
    return HierarchicalPolicy(make_planner_actor(cfg), make_teacher_skill(), config=cfg, **kw), cfg


@pytest.mark.parametrize("batch", [1, 64])
def test_hierarchy_shapes_and_dtypes(batch):
    policy, _ = make_policy()
    out = policy(synthetic_obs(batch))
    assert out["action"].shape == (batch, 16) and out["action"].dtype == torch.float32
    assert bool((out["action"].abs() <= 1).all())
    assert out["plan", "axis"].shape == (batch,) and out["plan", "axis"].dtype == torch.int64
    assert out["plan", "residual"].shape == (batch, 16)
    assert out["next", "history", "prev_plan", "axis"].shape == (batch, 6)
    assert torch.equal(out["next", "history", "prev_plan", "axis"][:, -1], out["plan", "axis"])
    assert "prev_skill" not in out.keys() and "prev_skill" not in out["next"].keys()  # z_t needs no state


def test_hierarchy_deterministic_under_seed():
    def run():
        torch.manual_seed(5)
        policy, _ = make_policy()
        return policy(synthetic_obs(8))["action"]

    assert torch.equal(run(), run())


@pytest.mark.parametrize(
    ("inputs", "width"),
    [("quat_diff", 6), ("position", 21), ("history", 96), ("plan_actions", 234), ("proprioception", 426)],
)
@pytest.mark.parametrize("feedback", [True, False])
def test_ablation_input_widths(inputs, width, feedback):
    cfg = PlannerConfig(inputs=inputs, use_skill_feedback=feedback, **SMALL)
    expected = width + (8 if feedback else 0)
    assert cfg.input_dim == expected
    policy, _ = make_policy(cfg)
    out = policy(synthetic_obs(3))
    assert out["plan", "obs"].shape == (3, expected)


def test_the_default_input_is_the_top_of_the_ladder():
    # the paper's final model: "incorporating proprioception yields the best performance"
    assert PlannerConfig().inputs == PLANNER_INPUT_SETS[-1] == "proprioception"
    assert PlannerConfig().input_dim == 426 + 8


def test_no_residual_switch_removes_head_and_residual_inputs():
    cfg = PlannerConfig(use_residual=False, **SMALL)
    assert cfg.input_dim == 96 + 6 * 7 + 6 * 2 * 16 + 8
    policy, _ = make_policy(cfg)
    out = policy(synthetic_obs(4))
    assert ("plan", "residual") not in out.keys(True)
    keep = (out["plan", "axis"] != STOP_INDEX).unsqueeze(-1)
    assert torch.allclose(out["action"], (out["skill", "action"] * keep).clamp(-1, 1))
    assert set(cfg.entropy_coeffs()) == {("plan", "axis_entropy")}


def test_invalid_input_set_is_rejected():
    with pytest.raises(ValueError, match="choose one of"):
        PlannerConfig(inputs="everything")
    assert PLANNER_INPUT_SETS[-1] == "proprioception"


def test_planner_features_use_only_recent_steps():
    cfg = PlannerConfig(inputs="history", use_skill_feedback=False)
    feats = PlannerFeatures(cfg)
    td = synthetic_obs(2)
    PlannerStateSource()(td)
    td["history", "planner_state", "object_quat"] = torch.cat(
        [torch.randn(2, 4, 4), td["history", "planner_state", "object_quat"]], dim=1
    )  # 10 steps; only the last 6 matter
    a = feats(td.clone())["plan", "obs"]
    td["history", "planner_state", "object_quat"][:, :4] = 5.0
    assert torch.allclose(feats(td)["plan", "obs"], a)


def test_stop_holds_targets_and_action_is_clamped():
    policy, _ = make_policy()
    td = synthetic_obs(16)
    out = policy(td)
    stop = out["plan", "axis"] == STOP_INDEX
    expected = torch.where(stop.unsqueeze(-1), out["plan", "residual"], out["skill", "action"] + out["plan", "residual"])
    assert torch.allclose(out["action"], expected.clamp(-1, 1))


def _rollout(policy, critic, batch=8, steps=4):
    frames = []
    for t in range(steps):
        td = synthetic_obs(batch, seed=t)
        with torch.no_grad():
            policy(td)
        frames.append(td)
    data = torch.stack(frames, dim=1)  # [B, T]
    nxt = data.exclude("next").clone()
    nxt.set("reward", torch.randn(batch, steps, 1))
    nxt.set("done", torch.zeros(batch, steps, 1, dtype=torch.bool))
    nxt.set("terminated", torch.zeros(batch, steps, 1, dtype=torch.bool))
    data.set("next", nxt.update(data.get("next")))
    GAE(gamma=0.99, lmbda=0.95, value_network=critic)(data)
    return data


def test_ppo_loss_finite_and_gradients_reach_planner_not_skill():
    policy, cfg = make_policy()
    critic = make_planner_critic(cfg)
    data = _rollout(policy, critic)
    loss = ClipPPOLoss(policy.planner, critic, entropy_coeff=cfg.entropy_coeffs())
    out = loss(data)
    heads = out["composite_entropy"]
    assert set(heads.keys(True, True)) == {("plan", "axis_entropy"), ("plan", "residual_entropy")}
    total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
    assert torch.isfinite(total)
    total.backward()
    planner_grads = [p.grad for p in policy.planner.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in planner_grads)
    assert any(g.abs().sum() > 0 for g in planner_grads)
    assert all(p.grad is None and not p.requires_grad for p in policy.skill.parameters())


def test_per_head_entropy_weights_are_applied():
    policy, _ = make_policy()
    cfg_axis_only = PlannerConfig(axis_entropy_coeff=1.0, residual_entropy_coeff=0.0, **SMALL)
    critic = make_planner_critic(cfg_axis_only)
    data = _rollout(policy, critic)
    out = ClipPPOLoss(policy.planner, critic, entropy_coeff=cfg_axis_only.entropy_coeffs())(data)
    axis_entropy = out["composite_entropy"]["plan", "axis_entropy"].mean()
    assert torch.allclose(out["loss_entropy"], -axis_entropy, atol=1e-5)
    assert 0 < float(axis_entropy) <= math.log(7) + 1e-5


def test_bf16_skill_keeps_float32_outputs_and_close_actions():
    """skill_dtype=bfloat16 rounds only the skill's own arithmetic: every output is float32 (as
    the specs say) and the student's action is within bf16 rounding of the float32 one."""
    torch.manual_seed(0)
    cfg = PlannerConfig()
    planner, skill = make_planner_actor(cfg), StudentSkill(StudentConfig())
    full = HierarchicalPolicy(planner, skill, config=cfg)
    half = HierarchicalPolicy(planner, skill, config=cfg, skill_dtype=torch.bfloat16)
    obs = synthetic_obs(16)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a, b = full(obs.clone()), half(obs.clone())
    for key in skill.out_keys:
        assert b.get(key).dtype == torch.float32, key
    torch.testing.assert_close(b["skill", "action"], a["skill", "action"], atol=0.05, rtol=0.05)
    assert not torch.equal(b["skill", "action"], a["skill", "action"])  # it did run in bf16
    with pytest.raises(ValueError, match="skill_dtype"):
        HierarchicalPolicy(planner, skill, config=cfg, skill_dtype=torch.float64)


def test_skill_stays_eval_and_frozen_after_train():
    policy, _ = make_policy()
    policy.train()
    assert policy.planner.training and not policy.skill.training
    assert not any(p.requires_grad for p in policy.skill.parameters())


def test_export_gives_the_same_action():
    torch.manual_seed(0)
    policy, _ = make_policy()
    td = synthetic_obs(4)
    td["history", "prev_plan", "axis"] = torch.randint(0, 7, (4, 6))
    td["history", "prev_plan", "residual"] = torch.randn(4, 6, 16)
    td["is_init"] = torch.zeros(4, 1, dtype=torch.bool)
    deploy = DeployablePolicy(policy)
    assert ("skill", "z") not in deploy.input_keys and ("next", "skill", "z") not in deploy.output_keys
    args = [td.get(k) for k in deploy.input_keys]
    program = export_policy(policy, td.clone())
    exported = program.module()(*args)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        reference = policy(td.clone())
    assert torch.allclose(exported[0], reference["action"], atol=1e-6)
    assert torch.equal(exported[1], reference["plan", "axis"])
    # Different inputs give a different action: the program is not a constant.
    i = deploy.input_keys.index(("history", "joint_pos"))
    args[i] = args[i] + 1.0
    assert not torch.allclose(program.module()(*args)[0], exported[0])


@pytest.mark.parametrize("batch", [1, 64])
def test_estimator_recursion_and_state_source(batch):
    cfg = EstimatorConfig(d_model=32, num_layers=1, ff_dim=64)
    est = StateEstimator(cfg)
    td = synthetic_obs(batch)
    td["skill", "z"] = torch.zeros(batch, 8)
    out = est(td)
    assert out["estimate", "object_pos"].shape == (batch, 3)
    q = out["estimate", "object_quat"]
    assert q.shape == (batch, 4) and torch.allclose(q.norm(dim=-1), torch.ones(batch), atol=1e-5)
    # Freshly initialised head holds the previous estimate (= the noisy observation at start).
    assert torch.allclose(out["estimate", "object_pos"], td["object_pos_obs"], atol=1e-6)
    # Recursion: the next step reads the written state and its last input pose is ŝ_t.
    nxt = synthetic_obs(batch, seed=1)
    nxt["skill", "z"] = torch.zeros(batch, 8)
    nxt["is_init"] = torch.zeros(batch, 1, dtype=torch.bool)  # the episode goes on (InitTracker's flag)
    nxt.update(out["next"])
    with torch.no_grad():
        est.head.bias.add_(0.01)
    out2 = est(nxt)
    assert torch.allclose(out2["estimate", "features"][:, -1, 48:51], out["estimate", "object_pos"])
    assert out2["history", "estimate", "object_pos"].shape == (batch, 6, 3)
    src = PlannerStateSource(source="estimate")
    assert torch.equal(src(out2)["history", "planner_state", "object_pos"], out2["history", "estimate", "object_pos"])
    src.use("noisy")
    assert torch.equal(src(out2)["history", "planner_state", "object_pos"], out2["history", "object_pos_obs"])
    with pytest.raises(ValueError, match="choose one of"):
        src.use("ground_truth")


def test_hierarchy_with_estimator_runs():
    cfg = PlannerConfig(**SMALL)
    est = StateEstimator(EstimatorConfig(d_model=32, num_layers=1, ff_dim=64))
    policy = HierarchicalPolicy(
        make_planner_actor(cfg), make_teacher_skill(), config=cfg,
        state_source=PlannerStateSource(source="estimate"), estimator=est,
    )  # fmt: skip
    out = policy(synthetic_obs(5))
    assert out["action"].shape == (5, 16) and ("next", "estimate", "features") in out.keys(True)


def test_deployed_loop_feeds_back_every_window_and_starts_from_is_init():
    torch.manual_seed(0)
    cfg = PlannerConfig(**SMALL)
    est = StateEstimator(EstimatorConfig(d_model=32, num_layers=1, ff_dim=64))
    policy = HierarchicalPolicy(make_planner_actor(cfg), StudentSkill(StudentConfig()), config=cfg,
                                state_source=PlannerStateSource(source="estimate"), estimator=est)  # fmt: skip
    deploy = DeployablePolicy(policy)
    fed_back = [k[1:] if len(k) > 2 else k[1] for k in deploy.output_keys[2:]]
    state = [k for k in deploy.input_keys if k in fed_back]
    # every recurrent input comes back as an output (estimator and student windows included)
    assert set(fed_back) == set(state) and {("history", "depth_embedding"), ("history", "estimate", "pose")} <= set(state)
    # first step: placeholder zeros everywhere the state goes, is_init set
    obs = synthetic_obs(3)
    ref = policy(obs.clone().set("is_init", torch.ones(3, 1, dtype=torch.bool)))
    args = []
    for k in deploy.input_keys:
        if k == "is_init":
            args.append(torch.ones(3, 1, dtype=torch.bool))
        elif k in state:
            args.append(torch.zeros_like(ref.get(("next", *k) if isinstance(k, tuple) else ("next", k))))
        else:
            args.append(obs.get(k))
    out = dict(zip(deploy.output_keys, deploy(*args), strict=True))
    poses = out["next", "history", "estimate", "pose"]
    torch.testing.assert_close(poses[:, -1, 3:].norm(dim=-1), torch.ones(3))  # a pose, not the zero placeholder
    torch.testing.assert_close(poses, ref["next", "history", "estimate", "pose"])
    torch.testing.assert_close(out["action"], ref["action"])


def test_heuristic_planner_picks_reducing_axis_and_stops():
    angles = torch.tensor([[0.5, 0, 0], [0, -0.5, 0], [0, 0, 0.5], [0, 0, 0.01]])
    goal = axis_angle_to_quat(angles)
    td = TensorDict({"object_quat_obs": torch.tensor([1.0, 0, 0, 0]).expand(4, 4), "goal_quat": goal}, [4])
    out = HeuristicPlanner(success_threshold=0.05)(td)
    assert out["plan", "axis"].tolist() == [0, 3, 4, STOP_INDEX]
    assert torch.equal(out["plan", "residual"], torch.zeros(4, 16))


@pytest.mark.parametrize("batch", [1, 64])
def test_from_scratch_baseline_shapes(batch):
    out = make_from_scratch_actor()(synthetic_obs(batch))
    assert out["action"].shape == (batch, 16) and out["action_log_prob"].shape == (batch,)


def test_sync_free_categorical_samples_the_categorical_distribution():
    """The exponential-race sampler draws each class with its probability (5 sigma bounds over
    100k draws per row) and keeps Categorical's shapes; the planner's axis head uses it, and
    runs deterministically (the most likely axis) without TorchRL's fallback warning."""
    from torch import distributions as D

    from dexhier.modules import SyncFreeCategorical

    torch.manual_seed(0)
    probs = torch.tensor([[0.05, 0.6, 0.0, 0.35], [0.25, 0.25, 0.25, 0.25]])
    d = SyncFreeCategorical(probs=probs)
    x = d.sample((100_000,))
    assert x.shape == (100_000, 2) and x.dtype == torch.int64
    freq = torch.stack([torch.bincount(x[:, b], minlength=4) for b in range(2)]).double() / 100_000
    sigma = (probs.double() * (1 - probs.double()) / 100_000).sqrt()
    assert ((freq - probs).abs() <= 5 * sigma + 1e-12).all(), freq
    assert not (x[:, 0] == 2).any()  # a zero-probability class is never drawn
    assert d.sample().shape == (2,)
    ref = D.Categorical(probs=probs)
    assert torch.equal(d.log_prob(x[:5]), ref.log_prob(x[:5])) and torch.equal(d.mode, ref.mode)
    actor = make_planner_actor(PlannerConfig(inputs="quat_diff", use_skill_feedback=False))
    td = TensorDict({("history", "planner_state", "object_quat"): torch.tensor([[[1.0, 0, 0, 0]]]),
                     "goal_quat": torch.tensor([[0.0, 1, 0, 0]])}, [1])  # fmt: skip
    dist = actor.get_dist(td)
    assert isinstance(dist.dists[("plan", "axis")], SyncFreeCategorical)
    import warnings

    with warnings.catch_warnings(), set_exploration_type(ExplorationType.DETERMINISTIC):
        warnings.simplefilter("error")
        out = actor(td.clone())
    assert out["plan", "axis"].item() == dist.dists[("plan", "axis")].logits.argmax(-1).item()


def test_an_estimator_beside_a_noisy_state_source_is_refused():
    cfg = PlannerConfig()
    estimator = StateEstimator(EstimatorConfig())
    policy = HierarchicalPolicy(make_planner_actor(cfg), make_teacher_skill(), config=cfg,
                                estimator=estimator)  # fmt: skip
    assert policy.state_source.source == "estimate"  # the default follows the estimator
    with pytest.raises(ValueError, match="never read"):
        HierarchicalPolicy(make_planner_actor(cfg), make_teacher_skill(), config=cfg,
                           estimator=estimator, state_source=PlannerStateSource(source="noisy"))  # fmt: skip


def test_a_hierarchy_config_other_than_the_planners_is_refused():
    with pytest.raises(ValueError, match="planner was built for"):
        HierarchicalPolicy(make_planner_actor(PlannerConfig(history_steps=6)), make_teacher_skill(),
                           config=PlannerConfig(history_steps=2))  # fmt: skip


def test_a_window_without_is_init_is_refused():
    # the primer's zero windows read as real history would pin the estimate to a zero quaternion
    est = StateEstimator(EstimatorConfig(d_model=32, num_layers=1, ff_dim=64))
    td = synthetic_obs(2)
    td["skill", "z"] = torch.zeros(2, 8)
    nxt = synthetic_obs(2, seed=1).update(est(td)["next"])
    nxt["skill", "z"] = torch.zeros(2, 8)
    with pytest.raises(KeyError, match="InitTracker"):
        est(nxt)


SMALL_STUDENT = dict(d_model=32, num_layers=1, ff_dim=64, head_hidden=(64,))


def _skill(kind: str):
    return make_teacher_skill() if kind == "teacher" else StudentSkill(StudentConfig(**SMALL_STUDENT))


def _estimated_policy(kind: str):
    cfg = PlannerConfig(**SMALL)
    est = StateEstimator(EstimatorConfig(d_model=32, num_layers=1, ff_dim=64))
    return HierarchicalPolicy(make_planner_actor(cfg), _skill(kind), config=cfg, estimator=est)


@pytest.mark.parametrize("kind", ["teacher", "student"])
def test_planner_and_estimator_read_the_z_the_skill_writes_this_step(kind):
    """z_t, not z_{t-1}: the skill's latent half runs before the estimator and the planner."""
    torch.manual_seed(0)
    policy = _estimated_policy(kind)
    first = policy(synthetic_obs(3, seed=0))
    td = synthetic_obs(3, seed=1).update(first["next"])  # the next step, its windows at the root
    td["is_init"] = torch.zeros(3, 1, dtype=torch.bool)
    expected = policy.skill.latent(td.clone())["skill", "z"]  # the skill alone, on this step's inputs
    out = policy(td)
    z = out["skill", "z"]
    assert not torch.allclose(z, first["skill", "z"])  # so reading z_{t-1} would show
    torch.testing.assert_close(z, expected, rtol=0, atol=0)
    torch.testing.assert_close(out["plan", "obs"][:, -8:], z, rtol=0, atol=0)  # the planner's feedback input
    torch.testing.assert_close(out["next", "estimate", "features"][:, -1, -8:], z, rtol=0, atol=0)  # f_t's z


@pytest.mark.parametrize("kind", ["teacher", "student"])
@pytest.mark.parametrize("estimated", [False, True])
def test_hierarchy_runs_on_its_declared_inputs_and_declares_what_it_writes(kind, estimated):
    cfg = PlannerConfig(**SMALL)
    policy = _estimated_policy(kind) if estimated else HierarchicalPolicy(make_planner_actor(cfg), _skill(kind),
                                                                          config=cfg)  # fmt: skip
    assert ("skill", "z") not in policy.in_keys and "rot_axis" not in policy.in_keys
    assert {("skill", "z"), ("skill", "action"), ("plan", "rot_axis"), "action"} <= set(policy.out_keys)
    assert not [k for k in [*policy.in_keys, *policy.out_keys] if "prev_skill" in k]
    assert "prev_skill" not in policy.make_tensordict_primer().primers.keys()
    out = policy(synthetic_obs(3).select(*policy.in_keys, strict=False))  # missing windows start fresh
    written = set(out.keys(True, True)) - set(policy.in_keys)
    assert written <= set(policy.out_keys), written - set(policy.out_keys)


def test_a_skill_without_halves_is_refused():
    from tensordict.nn import TensorDictModule

    whole = TensorDictModule(torch.nn.Linear(3, 16), in_keys=["rot_axis"], out_keys=[("skill", "action")])
    cfg = PlannerConfig(**SMALL)
    with pytest.raises(TypeError, match="latent"):
        HierarchicalPolicy(make_planner_actor(cfg), whole, config=cfg)
