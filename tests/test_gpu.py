"""CUDA-only checks: graph capture of the control step and reset (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from dexhier.envs import (
    RandomizationConfig,
    ReorientConfig,
    ReorientEnv,
    RotationConfig,
    RotationEnv,
    SceneConfig,
)

pytestmark = pytest.mark.gpu

SCENE = SceneConfig(objects=("tennis_ball", "cylinder_square"))


def _env(cls, cfg_cls, **kw):
    return cls(cfg_cls(num_worlds=64, device="cuda", grasp_cache=None, scene=SCENE, **kw))


def test_graph_matches_eager():
    """The captured step computes what the eager step computes (same seed, same actions)."""
    quiet = RandomizationConfig(push_prob=0.0)
    envs = [_env(RotationEnv, RotationConfig, use_graph=g, randomization=quiet, joint_noise=0.0) for g in (True, False)]
    tds = [e.reset() for e in envs]
    # the graph env's warm-ups advanced its generator: give both the same start state
    envs[1].sim.data.qpos.copy_(envs[0].sim.data.qpos)
    envs[1]._target.copy_(envs[0]._target)
    envs[1]._init_qpos.copy_(envs[0]._init_qpos)
    envs[1].sim.data.ctrl.copy_(envs[0].sim.data.ctrl)
    envs[1].sim.data.qvel.zero_()
    envs[0].sim.data.qvel.zero_()
    for name in ("body_mass", "body_inertia", "body_ipos", "geom_friction", "actuator_gainprm",
                 "actuator_biasprm", "body_invweight0", "dof_invweight0", "body_subtreemass"):
        getattr(envs[1].sim.model, name).copy_(getattr(envs[0].sim.model, name))
    gen = torch.Generator(device="cuda").manual_seed(1)
    for _ in range(5):
        action = torch.rand(64, 16, generator=gen, device="cuda") * 2 - 1
        outs = []
        for e, td in zip(envs, tds, strict=True):
            td["action"] = action.clone()
            outs.append(e.step(td)["next"])
    err = (outs[0]["object_pos"] - outs[1]["object_pos"]).abs().max().item()
    assert err < 2e-3, err
    assert torch.allclose(outs[0]["joint_target"], outs[1]["joint_target"], atol=1e-5)


def test_specs_and_rollout_on_cuda():
    for cls, cfg_cls in ((RotationEnv, RotationConfig), (ReorientEnv, ReorientConfig)):
        env = _env(cls, cfg_cls)
        check_env_specs(env)
        td = env.rollout(20, break_when_any_done=False)
        assert td.device.type == "cuda"
        assert torch.isfinite(td["next", "reward"]).all()


def test_partial_reset_on_cuda():
    env = _env(RotationEnv, RotationConfig)
    td = env.reset()
    td["action"] = torch.zeros(64, 16, device="cuda")
    env.step(td)
    before = env.sim.data.qpos.clone()
    mask = torch.zeros(64, 1, dtype=torch.bool, device="cuda")
    mask[::3] = True
    env.reset(td.set("_reset", mask))
    after = env.sim.data.qpos
    keep = ~mask[:, 0]
    assert torch.equal(after[keep], before[keep])
    assert not torch.equal(after[~keep], before[~keep])


def test_depth_inside_the_captured_step():
    """The depth image the graph produced equals an eager render of the same state."""
    env = _env(RotationEnv, RotationConfig, depth=True)
    td = env.reset()
    for _ in range(3):  # plain steps: no auto-reset may change the state after the last one
        td["action"] = torch.zeros(64, 16, device="cuda")
        td = env.step(td)["next"]
    from_graph = td["depth"]
    assert (from_graph > 0).any(dim=(-1, -2, -3)).float().mean() > 0.9  # objects are in view
    env.sim.kinematics()
    eager = env.camera.render().clone()
    torch.testing.assert_close(from_graph, eager)


def test_partial_reset_graph_draws_only_its_worlds():
    """The captured reset renders (and noises) only the reset worlds' depth; the others keep
    their image bit for bit (with noise on, a redraw would change it)."""
    from dexhier.render import DepthNoiseConfig

    env = _env(RotationEnv, RotationConfig, depth=True, depth_noise=DepthNoiseConfig(gaussian_std=0.002))
    td = env.reset()
    td["action"] = torch.zeros(64, 16, device="cuda")
    stepped = env.step(td)["next"]
    mask = (torch.arange(64, device="cuda") % 2 == 0).unsqueeze(-1)
    env.reset(stepped.clone().set("_reset", mask))
    after = env.camera.depth.clone()  # the env's own buffer: the merge would hide a redraw
    keep = ~mask.squeeze(-1)
    torch.testing.assert_close(after[keep], stepped["depth"][keep], rtol=0, atol=0)
    env.sim.kinematics()
    full = env.camera.render().clone()  # an eager render of every world's current state
    assert torch.equal(after[~keep] > 0, full[~keep] > 0)  # the same object pixels, other noise


def test_fast_math_depth_matches_the_precise_kernels():
    """DepthRendererConfig.fast_math (approximate division and sqrt) keeps the image: the same
    object masks to within a few edge pixels and depths within a few 0.01 mm quanta."""
    import trimesh
    from helpers.scenes import random_states, scene_batch, toy_hand_scene

    from dexhier.render import DepthRenderer, DepthRendererConfig, sample_surface_points

    mesh = trimesh.creation.cylinder(radius=0.025, height=0.07, sections=48)
    scene = toy_hand_scene(mesh)
    b = scene_batch(scene, random_states(scene, 256, seed=2))
    images = []
    for fast in (False, None):  # None, the default, is fast math on CUDA
        r = DepthRenderer.from_mujoco(scene.model, num_worlds=256, occluder_geoms=scene.occluder_geoms,
                                      samples=[sample_surface_points(mesh, 1024)], device="cuda",
                                      config=DepthRendererConfig(fast_math=fast),
                                      generator=torch.Generator(device="cuda").manual_seed(0))  # fmt: skip
        args = [x.cuda() for x in (b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat)]
        assert r.fast_math is (fast is None)
        images.append(r.render(*args, torch.zeros(256, dtype=torch.int32, device="cuda")).clone())
    precise, fast = images
    mp, mf = precise > 0, fast > 0
    assert mp.sum() > 256 * 20  # objects are in view (about 35 pixels each on the CPU)
    assert (mp != mf).sum() <= 1e-3 * mp.sum()
    both = mp & mf
    assert (precise[both] - fast[both]).abs().max() <= 5e-5


def test_stack_auto_reset_never_waits_for_the_gpu():
    """On CUDA the env stack's auto-reset (SyncFreeResetEnv, with the stages' primers and blank
    depth) runs under sync-debug "error" through partial resets; TorchRL's own maybe_reset
    would raise there."""
    from dexhier.modules.recurrent import make_window_primer
    from dexhier.training.env_stack import EnvStackConfig, make_env_stack

    cfg = RotationConfig(num_worlds=64, device="cuda", grasp_cache=None, scene=SCENE, episode_length=3)
    primer = make_window_primer({("history", "w"): (4, 2), ("history", "k"): (3,)},
                                dtypes={("history", "k"): torch.int64})  # fmt: skip
    env = make_env_stack(RotationEnv(cfg), EnvStackConfig(joint_history=3, object_history=2, blank_depth=(8, 8)),
                         extra=[primer])  # fmt: skip
    td = env.reset()
    for _ in range(4):  # warm-up through a full reset
        td["action"] = torch.zeros(64, 16, device="cuda")
        _, td = env.step_and_maybe_reset(td)
    td = env.reset(td.set("_reset", (torch.arange(64, device="cuda") < 32).unsqueeze(-1)))
    partial = 0
    for _ in range(3):  # the two halves end their episodes at different steps
        td["action"] = torch.zeros(64, 16, device="cuda")
        root = env._step_mdp(env.step(td))
        partial += int(0 < int(root["done"].sum()) < 64)  # read before the merge rewrites it
        torch.cuda.synchronize()
        torch.cuda.set_sync_debug_mode("error")
        try:
            td = env.maybe_reset(root)
        finally:
            torch.cuda.set_sync_debug_mode("default")
    assert partial >= 1 and not bool(td["done"].any())


def _step_without_sync(learner, mb) -> dict:
    """One minibatch step after a warm-up one, under sync-debug "error" (a sync raises)."""
    learner.minibatch_step(mb.clone())  # warm-up: optimizer state, cuBLAS handles
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        return learner.minibatch_step(mb.clone())
    finally:
        torch.cuda.set_sync_debug_mode("default")


def test_ppo_minibatch_step_never_waits_for_the_gpu():
    """Loss, backward, clipping, fused Adam and the KL-adaptive rate run without a host sync."""
    from test_objectives_ppo import learner_and_minibatch

    row = _step_without_sync(*learner_and_minibatch("cuda"))
    assert all(torch.isfinite(v).all() for v in row.values())


def test_graphed_minibatch_step_matches_the_eager_one():
    """The captured PPO step (``cuda_graph``) reads each new minibatch and updates the same
    parameters and learning rate as the eager step, through warm-up, capture and replays."""
    from test_objectives_ppo import learner_and_minibatch

    torch.manual_seed(0)
    eager, mb = learner_and_minibatch("cuda")
    torch.manual_seed(0)
    graphed, _ = learner_and_minibatch("cuda", cuda_graph=True)
    step = graphed._graph_step()
    for i in range(6):  # one eager warm-up, the capture (which also steps), four replays
        mb_i = mb.clone()
        mb_i["obs"] += 0.1 * i  # a new minibatch each time: the graph must read it
        row_e, row_g = eager.minibatch_step(mb_i.clone()), step(mb_i.clone())
        for k in ("loss_objective", "loss_critic", "grad_norm", "kl_approx"):
            torch.testing.assert_close(row_g[k], row_e[k], rtol=1e-4, atol=1e-6)
    for p_e, p_g in zip(eager.params, graphed.params, strict=True):
        torch.testing.assert_close(p_g, p_e, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(graphed.schedule.lr, eager.schedule.lr)


@pytest.mark.parametrize("stage", ["teacher", "planner", "baseline"])
def test_stage_minibatch_step_never_waits_and_captures(stage):
    """Each PPO stage's step (the planner's with its composite action and per-head entropy
    weights) runs without a host sync, and ``ppo.cuda_graph`` (on in every ``full`` preset)
    captures it (a capture fails on any sync or host copy) and replays it."""
    from test_ppo_loss import stage_learner_and_minibatch

    parts, mb = stage_learner_and_minibatch(stage, "cuda", 64, "ppo.cuda_graph=true")
    learner = parts.learner
    _step_without_sync(learner, mb)
    step = learner._graph_step()  # CudaGraphModule synchronises by itself: no debug mode here
    rows = [step(mb.clone()) for _ in range(4)]  # warm-up, capture, two replays
    assert all(torch.isfinite(v).all() for row in rows for v in row.values())
    parts.env.close()


def test_phase_clock_books_the_collections_gpu_tail_to_the_collection():
    """The trainer's collect/update split follows the GPU: work queued before the batch-ready
    mark counts as collection even though the host reached the mark at once."""
    import time

    from dexhier.training.phase_clock import PhaseClock

    x = torch.randn(4096, 4096, device="cuda")
    torch.tanh(x @ x)  # warm-up: cuBLAS set-up and kernel loading stay out of the timed window
    torch.cuda.synchronize()
    clock = PhaseClock(torch.device("cuda"))
    t0 = clock.start()
    for _ in range(50):  # "collection": queued, not waited for
        x = torch.tanh(x @ x)
    t1 = clock.mark()
    time.sleep(0.01)  # "update": host-only
    now = clock.stop()
    collect_s, update_s = clock.phases(t0, t1, now)
    assert t1 - t0 < 0.5 * collect_s  # the host got past the collection long before the GPU
    assert collect_s + update_s == pytest.approx(now - t0, rel=0.2, abs=2e-3)


def test_planner_actor_samples_without_a_sync():
    """The planner's axis head (SyncFreeCategorical) samples under sync-debug "error";
    torch.distributions.Categorical's multinomial checks its probabilities on the host."""
    from tensordict import TensorDict

    from dexhier.modules import PlannerConfig, make_planner_actor

    actor = make_planner_actor(PlannerConfig(inputs="quat_diff", use_skill_feedback=False)).cuda()
    n = 4096
    quat = torch.nn.functional.normalize(torch.randn(n, 1, 4, device="cuda"), dim=-1)
    td = TensorDict({("history", "planner_state", "object_quat"): quat,
                     "goal_quat": torch.nn.functional.normalize(torch.randn(n, 4, device="cuda"), dim=-1)},
                    [n], device="cuda")  # fmt: skip
    actor(td.clone())  # warm-up (lazy inits, cuBLAS handles)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        out = actor(td.clone())
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert out["plan", "axis"].shape == (n,) and out["plan", "axis"].dtype == torch.int64
