"""RotationEnv / ReorientEnv: specs, resets, seeding, faults, tasks, TorchRL integration."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import CatFrames, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from dexhier.envs import (
    ENV_REGISTRY,
    ReorientConfig,
    ReorientEnv,
    RotationConfig,
    RotationEnv,
    SceneConfig,
)
from dexhier.envs.reorient import sample_goal_rotation
from dexhier.envs.rotation import AXES
from dexhier.rotations import quat_distance, quat_to_axis_angle

N = 4
SCENE = SceneConfig(objects=("tennis_ball", "cylinder_square"))


def make_rotation(**kw) -> RotationEnv:
    return RotationEnv(RotationConfig(num_worlds=N, scene=SCENE, **kw))


@pytest.fixture(scope="module")
def rot_env() -> RotationEnv:
    return make_rotation()


@pytest.mark.parametrize("name", sorted(ENV_REGISTRY))
def test_every_registered_env_builds_steps_and_passes_specs(name):
    cls, cfg_cls = ENV_REGISTRY[name]
    env = cls(cfg_cls(num_worlds=N, scene=SCENE))
    check_env_specs(env)
    td = env.rollout(3, break_when_any_done=False)
    assert td.batch_size == (N, 3)
    assert torch.isfinite(td["next", "reward"]).all()


def test_reward_is_the_sum_of_its_terms(rot_env):
    td = rot_env.rollout(3, break_when_any_done=False)
    nxt = td["next"]
    total = sum(nxt["info", k] for k in rot_env._reward_terms)
    torch.testing.assert_close(total, nxt["reward"])
    clip = rot_env.config.angvel_clip
    assert (nxt["info", "rotate_reward"].abs() <= clip + 1e-6).all()
    for k in ("linvel_penalty", "pose_penalty", "torque_penalty", "work_penalty"):
        assert (nxt["info", k] <= 0).all()
    for k in ("torque", "work", "dof_acc", "dof_vel", "lin_vel"):
        assert (nxt["info", k] >= 0).all() and torch.isfinite(nxt["info", k]).all()
    assert (nxt["info", "torque"] <= 0.5 + 1e-6).all()


def test_targets_follow_relative_actions_and_limits(rot_env):
    td = rot_env.reset()
    start = td["joint_target"].clone()
    td["action"] = torch.ones(N, 16)
    out = rot_env.step(td)["next"]
    expected = torch.minimum(start + 1.0 / 24.0, rot_env.joint_hi)
    torch.testing.assert_close(out["joint_target"], expected)
    torch.testing.assert_close(rot_env.sim.data.ctrl, expected)


def test_partial_reset_touches_only_masked_worlds(rot_env):
    td = rot_env.reset()
    td["action"] = torch.zeros(N, 16)
    rot_env.step(td)
    qpos, target, steps = rot_env.sim.data.qpos.clone(), rot_env._target.clone(), rot_env._steps.clone()
    mass = rot_env.sim.model.body_mass.clone()
    mask = torch.tensor([[True], [False], [False], [True]])
    rot_env.reset(td.set("_reset", mask))
    keep = ~mask[:, 0]
    assert torch.equal(rot_env.sim.data.qpos[keep], qpos[keep])
    assert torch.equal(rot_env._target[keep], target[keep])
    assert torch.equal(rot_env.sim.model.body_mass[keep], mass[keep])
    assert torch.equal(rot_env._steps[keep], steps[keep]) and (rot_env._steps[~keep] == 0).all()


def test_seeded_cpu_rollouts_are_reproducible():
    outs = []
    for _ in range(2):
        env = make_rotation(seed=3)
        env.set_seed(11)
        torch.manual_seed(0)
        outs.append(env.rollout(3, break_when_any_done=False))
    for key in (("next", "object_pos"), ("next", "joint_pos"), ("next", "reward"), "rot_axis_id"):
        assert torch.equal(outs[0][key], outs[1][key]), key


def test_caller_sets_the_axis_and_the_axis_rotates_the_reward():
    env = make_rotation(randomization=RotationConfig().randomization.__class__(enabled=False))
    td = env.reset(env.reset().set("commanded_axis_id", torch.tensor([0, 1, 4, 5])))
    torch.testing.assert_close(td["rot_axis"], AXES[[0, 1, 4, 5]])
    with pytest.raises(ValueError, match="commanded_axis_id"):
        env.reset(td.set("commanded_axis_id", torch.tensor([0, 1, 9, 2])))


def test_auto_reset_draws_a_new_axis():
    """The carried-over ``rot_axis_id`` observation must not pin the next episode's axis."""
    env = make_rotation(episode_length=1, axes=(0, 1, 2, 3, 4, 5))
    td = env.reset()
    seen = set()
    for _ in range(6):
        td["action"] = torch.zeros(N, 16)
        _, td = env.step_and_maybe_reset(td)
        seen |= set(td["rot_axis_id"].tolist())
    assert len(seen) >= 4


@pytest.mark.parametrize("extra_checks", [False, True])
def test_drop_terminates_and_episode_length_truncates(extra_checks):
    """Height alone ends an episode by default (HORA); the depth and radius checks are opt-in."""
    env = make_rotation(episode_length=2, **({"drop_depth": 0.04, "drop_radius": 0.12} if extra_checks else {}))
    td = env.reset()
    env.sim.data.qpos[0, 18] = 0.3  # world 0's object falls far below the palm
    env.sim.data.qpos[1, 18] -= 0.05  # world 1's slips out of the fingertips, still above the palm
    env.sim.data.qpos[2, 16] += 0.2  # world 2's is pushed 20 cm sideways, at the same height
    td["action"] = torch.zeros(N, 16)
    out = env.step(td)["next"]
    assert out["terminated"][0].item() and out["done"][0].item()
    assert out["terminated"][1].item() == extra_checks
    assert out["terminated"][2].item() == extra_checks
    assert not out["terminated"][3].item()
    out = env.step(out.set("action", torch.zeros(N, 16)))["next"]
    assert out["truncated"][3].item()


def test_priv_info_maps_the_drawn_physics_to_unit_range(rot_env):
    from dexhier.envs.base import PRIV_SCALE_RANGE
    from dexhier.envs.objects import ALL_OBJECTS, make_object

    td = rot_env.reset()
    priv, r = td["priv_info"], rot_env.config.randomization
    torch.testing.assert_close(priv[:, :3], td["object_pos"])
    assert (priv[:, 3:].abs() <= 1.0).all()
    mass, friction, com = rot_env.randomizer.priv[:, 0], rot_env.randomizer.priv[:, 1], rot_env.randomizer.priv[:, 2:]
    lo, hi = r.mass
    torch.testing.assert_close(priv[:, 4], (2 * mass - lo - hi) / (hi - lo))
    lo, hi = r.friction
    torch.testing.assert_close(priv[:, 5], (2 * friction - lo - hi) / (hi - lo))
    torch.testing.assert_close(priv[:, 6:], com / r.com_offset)
    # the scale range covers every registered object's sizes with the default jitter
    jitter = SceneConfig().scale_jitter
    scales = [s for name in ALL_OBJECTS for s in make_object(name).scales]
    assert PRIV_SCALE_RANGE == pytest.approx((min(scales) - jitter, max(scales) + jitter))


def test_joint_noise_is_uniform_within_its_half_width():
    env = make_rotation(joint_noise=0.02)
    noise = torch.cat([env.reset()["joint_pos"] - env.sim.data.qpos[:, :16] for _ in range(4)])
    assert noise.abs().max() <= 0.02 + 1e-6
    # uniform on [-0.02, 0.02]: std 0.02 / sqrt(3), far above a Gaussian's tail share beyond 0.02
    assert 0.009 < float(noise.std()) < 0.014


def test_staggered_first_episodes_truncate_at_spread_steps_and_repeat_under_a_seed():
    def truncation_steps(seed: int) -> list[int]:
        env = RotationEnv(RotationConfig(num_worlds=16, scene=SCENE, episode_length=6, stagger_episodes=True,
                                         seed=seed))  # fmt: skip
        td, first = env.reset(), [0] * 16
        for t in range(1, 7):
            td = env.step(td.set("action", torch.zeros(16, 16)))["next"]
            for w in torch.nonzero(td["truncated"][:, 0]).flatten().tolist():
                first[w] = first[w] or t
        # a partial (auto-)reset starts the world at step 0: its next episode has the full length
        mask = td["truncated"].clone()
        env.reset(td.set("_reset", mask))
        assert mask.all() and env._steps.eq(0).all()
        return first

    first = truncation_steps(0)
    assert all(1 <= t <= 6 for t in first) and len(set(first)) >= 3  # spread over the episode
    assert truncation_steps(0) == first
    plain = RotationEnv(RotationConfig(num_worlds=4, scene=SCENE, episode_length=6))
    plain.reset()
    assert plain._steps.eq(0).all()  # off by default (evaluation: full first episodes)


def test_faults_are_counted_reset_and_truncate():
    env = make_rotation()
    td = env.reset()
    start = env._init_qpos.clone()
    env.sim.data.qvel[2, 5] = float("nan")
    out = env.step(td.set("action", torch.ones(N, 16)))["next"]  # targets move: the rewind must undo it
    assert out["info", "sim_faults"][:, 0].tolist() == [0, 0, 1, 0]
    # the reported targets are the ones in force: the faulted world's were rewound with it
    torch.testing.assert_close(out["joint_target"], env.sim.data.ctrl)
    torch.testing.assert_close(out["joint_target"][2], start[2, :16])
    assert out["truncated"][2].item() and not out["terminated"][2].item()
    assert env.fault_count.item() == 1
    assert torch.isfinite(env.sim.data.qvel).all()
    torch.testing.assert_close(env.sim.data.qpos[2], start[2])  # back at the episode start
    assert out["reward"][2].item() == 0.0
    for key in out["info"].keys():
        assert torch.isfinite(out["info", key].float()).all(), key  # no NaN leaks into logged means


@pytest.mark.parametrize("what", ["joint_spin", "object_thrown"])
def test_finite_divergence_is_a_fault_and_the_other_worlds_are_untouched(what):
    """A joint spun to 1e11 rad/s (beyond MuJoCo's 1e10 bound) or an object thrown at 1e4 m/s
    (finite, beyond the physical speed bound) is counted and reset; no reward of it goes out."""
    env, twin = make_rotation(), make_rotation()
    td, twin_td = env.reset(), twin.reset()
    w = 1
    if what == "joint_spin":
        env.sim.data.qvel[w, 2] = 1e11
    else:
        env.sim.data.qvel[w, env.scene.object_dof] = 1e4
    action = torch.full((N, 16), 0.3)
    out = env.step(td.set("action", action))["next"]
    ref = twin.step(twin_td.set("action", action))["next"]
    assert out["info", "sim_faults"][:, 0].tolist() == [int(i == w) for i in range(N)]
    assert env.fault_count.item() == 1 and out["reward"][w].item() == 0.0 and out["truncated"][w].item()
    assert out["reward"].abs().max() < 10.0
    others = torch.arange(N) != w
    assert torch.equal(env.sim.data.qpos[others], twin.sim.data.qpos[others])
    assert torch.equal(out["reward"][others], ref["reward"][others])


def test_collector_with_transforms():
    env = TransformedEnv(make_rotation(), StepCounter())
    env.append_transform(RewardSum())
    env.append_transform(CatFrames(N=3, dim=-1, in_keys=["joint_pos"], out_keys=[("history", "joint_pos")]))
    collector = Collector(env, policy=None, frames_per_batch=N * 4, total_frames=N * 8)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2
    b = batches[-1]
    assert b["next", "history", "joint_pos"].shape == (N, 4, 48)
    assert b["next", "step_count"].max() >= 4
    assert "episode_reward" in b["next"].keys()


@pytest.mark.parametrize("protocol", ["so3", "single", "multi"])
def test_goal_protocols(protocol):
    gen = torch.Generator().manual_seed(0)
    q = sample_goal_rotation(protocol, 512, gen, AXES)
    torch.testing.assert_close(q.norm(dim=-1), torch.ones(512))
    angle = quat_to_axis_angle(q).norm(dim=-1)
    if protocol == "single":
        ok = torch.isclose(angle, torch.tensor(math.pi / 2), atol=1e-4) | torch.isclose(angle, torch.tensor(math.pi), atol=1e-4)
        assert ok.all()
    elif protocol == "multi":
        # two perpendicular quarter turns compose to a 2π/3 rotation
        torch.testing.assert_close(angle, torch.full((512,), 2 * math.pi / 3), atol=1e-4, rtol=0)
    else:
        # uniform on SO(3): the angle has density (1 - cos θ) / π, mean π/2 + 2/π
        assert abs(angle.mean().item() - (math.pi / 2 + 2 / math.pi)) < 0.06


def test_reorient_reward_success_and_noise():
    env = ReorientEnv(ReorientConfig(num_worlds=N, scene=SCENE, goal="single", success_threshold=3.0))
    td = env.rollout(2, break_when_any_done=False)
    nxt = td["next"]
    d = quat_distance(nxt["object_quat"], nxt["goal_quat"])
    torch.testing.assert_close(nxt["goal_distance"][..., 0], d, atol=1e-5, rtol=0)
    torch.testing.assert_close(nxt["info", "distance_reward"][..., 0], 1.0 / (d + 0.1), atol=1e-4, rtol=1e-4)
    assert torch.equal(nxt["success"][..., 0], d < 3.0)
    noise = quat_distance(nxt["object_quat"], nxt["object_quat_obs"])
    assert (noise > 0).all() and noise.mean() < 0.3
    assert ((nxt["object_pos"] - nxt["object_pos_obs"]).abs().max() < 0.05)
    # a faulted world is rewound to its start: that pose is no success, even within the threshold
    td = env.reset()
    i = int(torch.nonzero(td["goal_distance"][:, 0] < 3.0)[0])  # a world whose start is a "success"
    env.sim.data.qvel[i, 0] = float("nan")
    out = env.step(td.set("action", torch.zeros(N, 16)))["next"]
    assert out["info", "sim_faults"][i, 0] == 1 and out["goal_distance"][i, 0] < 3.0
    assert not out["success"][i].item()
    others = torch.arange(N) != i
    assert torch.equal(out["success"][others, 0], out["goal_distance"][others, 0] < 3.0)


def test_reorient_goal_reached_holds_until_the_episode_resets():
    env = ReorientEnv(ReorientConfig(num_worlds=N, scene=SCENE, goal="single", success_threshold=0.3))
    td = env.reset()
    assert not td["goal_reached"].any()  # goals are π/2 or π away at the start
    _, quat = env.sim.object_pose()
    env._goal[0] = quat[0]  # world 0's goal is where its object is: success at the next step
    td = env.step(td.set("action", torch.zeros(N, 16)))["next"]
    assert td["success"][0, 0] and td["goal_reached"][0, 0] and not td["goal_reached"][1:].any()
    env._goal[0] = -env._goal[0].roll(1)  # now far away: success ends, the episode's reach stays
    td = env.step(td.set("action", torch.zeros(N, 16)))["next"]
    assert not td["success"][0, 0] and td["goal_reached"][0, 0]
    reset = torch.zeros(N, 1, dtype=torch.bool)
    reset[0] = True
    td = env.reset(td.set("_reset", reset))
    assert not td["goal_reached"].any()


def test_reaching_the_goal_ends_the_episode_and_a_dropped_object_at_its_goal_is_no_success():
    assert ReorientConfig().terminate_on_success  # the planner's and the baseline's episodes end at success
    env = ReorientEnv(ReorientConfig(num_worlds=N, scene=SCENE, goal="single", success_threshold=0.3))
    td = env.reset()
    _, quat = env.sim.object_pose()
    env._goal[:2] = quat[:2]  # worlds 0 and 1 sit at their goals
    env.sim.data.qpos[1, 18] = 0.3  # ... but world 1's object falls out of the hand
    out = env.step(td.set("action", torch.zeros(N, 16)))["next"]
    assert out["terminated"][0, 0] and out["success"][0, 0] and out["goal_reached"][0, 0] and out["done"][0, 0]
    assert out["terminated"][1, 0] and not out["success"][1, 0] and not out["goal_reached"][1, 0]
    assert not out["done"][2:].any() and not out["goal_reached"][2:].any()
    # off: the episode goes on at the goal
    env = ReorientEnv(ReorientConfig(num_worlds=N, scene=SCENE, goal="single", success_threshold=0.3,
                                     terminate_on_success=False))  # fmt: skip
    td = env.reset()
    env._goal[0] = env.sim.object_pose()[1][0]
    out = env.step(td.set("action", torch.zeros(N, 16)))["next"]
    assert out["success"][0, 0] and not out["done"][0, 0]


HORA_WEIGHTS = dict(w_linvel=0.3, w_pose=0.3, w_torque=0.1, w_work=2.0)


def test_reorient_penalties_are_horas_terms_and_off_by_default():
    env = ReorientEnv(ReorientConfig(num_worlds=N, scene=SCENE, joint_noise=0.0, terminate_on_success=False,
                                     **HORA_WEIGHTS))  # fmt: skip
    start = env.reset()
    td = start.clone()
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        td = env.step(td.set("action", 2 * torch.rand(N, 16, generator=gen) - 1))["next"]
        info = td["info"]
        total = sum(info[k] for k in env._reward_terms)
        torch.testing.assert_close(total, td["reward"])
        lin, _ = env.sim.object_velocity()
        torch.testing.assert_close(info["linvel_penalty"][:, 0], -0.3 * lin.abs().sum(-1))
        pose = ((td["joint_pos"] - start["joint_pos"]) ** 2).sum(-1)  # joint_noise=0: the true q
        torch.testing.assert_close(info["pose_penalty"][:, 0], -0.3 * pose)
        torch.testing.assert_close(info["torque_penalty"], -0.1 * info["torque_sq"])
        torch.testing.assert_close(info["work_penalty"], -2.0 * info["power_sq"])
        assert (info["torque_penalty"] < 0).all() and (info["pose_penalty"] < 0).all()
    plain = ReorientEnv(ReorientConfig(num_worlds=N, scene=SCENE)).rollout(2, break_when_any_done=False)["next"]
    for k in ("linvel_penalty", "pose_penalty", "torque_penalty", "work_penalty"):
        assert (plain["info", k] == 0).all(), k
    torch.testing.assert_close(plain["reward"], plain["info", "distance_reward"] + plain["info", "success_bonus"])
    with pytest.raises(ValueError, match="w_pose"):
        ReorientConfig(w_pose=-0.3)
