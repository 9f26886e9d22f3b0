"""PPO learns (not just runs): a batched 2-D point-reaching toy env through the shared loop."""

from __future__ import annotations

import math

import pytest
import torch
from helpers.ppo import collected_batch, learner_and_minibatch, step_on_meta
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase, RewardSum, StepCounter, TransformedEnv

from dexhier.modules.skill_policy import make_skill_ppo_actor
from dexhier.objectives import PPOConfig, PPOLearner
from dexhier.objectives.adaptive_lr import AdaptiveKLLearningRate
from dexhier.objectives.ppo_loss import (
    KL_REF_LOC,
    KL_REF_SCALE,
    POLICY_LOC,
    POLICY_SCALE,
    gaussian_head,
)
from dexhier.training import LoopConfig, StageParts, stage_collector, train


class PointReach(EnvBase):
    """``[N]`` points in the plane move by 0.1·a toward a goal; reward −‖p − g‖; 20 steps."""

    def __init__(self, num_worlds: int, *, horizon: int = 20):
        super().__init__(batch_size=torch.Size([num_worlds]), device="cpu")
        self.horizon = horizon
        self.observation_spec = Composite(obs=Unbounded(shape=(num_worlds, 4)), shape=(num_worlds,))
        self.action_spec = Bounded(-1.0, 1.0, shape=(num_worlds, 2))
        self.reward_spec = Unbounded(shape=(num_worlds, 1))
        self._gen = torch.Generator().manual_seed(0)
        self.pos = torch.zeros(num_worlds, 2)
        self.goal = torch.zeros(num_worlds, 2)
        self.t = torch.zeros(num_worlds, dtype=torch.long)

    def _obs(self):
        return torch.cat([self.pos, self.goal], -1)

    def _reset(self, td=None, **kw):
        mask = td.get("_reset").reshape(-1) if td is not None and "_reset" in td.keys() else torch.ones(self.batch_size, dtype=torch.bool)
        n = self.batch_size[0]
        self.pos = torch.where(mask[:, None], torch.rand(n, 2, generator=self._gen) * 2 - 1, self.pos)
        self.goal = torch.where(mask[:, None], torch.rand(n, 2, generator=self._gen) * 2 - 1, self.goal)
        self.t = torch.where(mask, 0, self.t)
        z = torch.zeros(n, 1, dtype=torch.bool)
        return TensorDict({"obs": self._obs(), "done": z, "terminated": z.clone(), "truncated": z.clone()}, self.batch_size)

    def _step(self, td):
        self.pos = (self.pos + 0.1 * td.get("action").clamp(-1, 1)).clamp(-1.5, 1.5)
        self.t = self.t + 1
        truncated = (self.t >= self.horizon)[:, None]
        reward = -(self.pos - self.goal).norm(dim=-1, keepdim=True)
        return TensorDict({"obs": self._obs(), "reward": reward, "done": truncated.clone(),
                           "terminated": torch.zeros_like(truncated), "truncated": truncated}, self.batch_size)

    def _set_seed(self, seed):
        self._gen.manual_seed(int(seed or 0))


def _parts(num_worlds: int, horizon: int, cfg: PPOConfig) -> StageParts:
    env = TransformedEnv(PointReach(num_worlds), RewardSum())
    env.append_transform(StepCounter())
    net = nn.Sequential(nn.Linear(4, 64), nn.Tanh(), nn.Linear(64, 2))
    actor = make_skill_ppo_actor(TensorDictModule(net, in_keys=["obs"], out_keys=[("skill", "action")]),
                                 action_dim=2, init_std=0.5)
    critic_net = nn.Sequential(nn.Linear(4, 64), nn.Tanh(), nn.Linear(64, 1))
    from torchrl.modules import ValueOperator

    critic = ValueOperator(critic_net, in_keys=["obs"])
    learner = PPOLearner(actor, critic, config=cfg, frames_per_batch=num_worlds * horizon, device="cpu")
    return StageParts(env=env, policy=actor, learner=learner, modules={"actor": actor, "critic": critic})


@pytest.mark.parametrize("seed", [0, 1])
def test_ppo_reward_rises_on_point_reaching(tmp_path, seed):
    torch.manual_seed(seed)
    cfg = PPOConfig(lr=3e-3, minibatch_size=256, epochs=4, critic_coeff=1.0, lr_max=1e-2)
    parts = _parts(64, 16, cfg)
    loop = LoopConfig(total_frames=64 * 16 * 60, horizon=16, checkpoint_every=60,
                      out_dir=str(tmp_path), seed=seed, progress=False)
    result = train(parts, loop)
    rewards = [row["reward"] for row in result.curve]
    first, last = sum(rewards[:5]) / 5, sum(rewards[-5:]) / 5
    # A random policy drifts (~ -0.85 per step); a learnt one closes most of the distance.
    assert last > first + 0.3, (first, last)
    assert last > -0.4, (first, rewards[-5:])
    assert all(row["grad_norm"] >= 0 for row in result.curve)
    assert (tmp_path / "latest.pt").exists() and (tmp_path / "curve.csv").exists()


def test_adaptive_kl_schedule_rules():
    opt = torch.optim.Adam([nn.Parameter(torch.zeros(1))], lr=torch.tensor(5e-3))
    sched = AdaptiveKLLearningRate(opt, lr=5e-3, target_kl=0.02, lr_min=1e-4, lr_max=1e-2)
    assert torch.isclose(sched.step(torch.tensor(0.05)), torch.tensor(5e-3 / 1.5))  # > 2x target
    assert torch.isclose(sched.step(torch.tensor(0.02)), torch.tensor(5e-3 / 1.5))  # in band: kept
    assert torch.isclose(sched.step(torch.tensor(0.001)), torch.tensor(5e-3))  # < target / 2
    for _ in range(10):
        sched.step(torch.tensor(0.0))
    assert float(opt.param_groups[0]["lr"]) == pytest.approx(1e-2)  # clamped at lr_max


def test_loss_kl_is_zero_before_a_step_and_tracks_a_known_policy_shift():
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    torch.manual_seed(0)
    learner, mb = learner_and_minibatch("cpu", 8192)
    actor = learner.loss.actor_network
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        actor(mb)  # actions and their log-probabilities from the collecting policy
    assert float(learner.loss(mb.clone())["kl"]) == pytest.approx(0.0, abs=1e-6)
    net = actor.module[0].module[0].module  # the skill's nn.Sequential
    with torch.no_grad():
        net[-1].bias += 0.1  # every mean moves by 0.1 at std 0.5 (4 dims)
    out = learner.loss(mb.clone())
    exact = 4 * 0.1**2 / (2 * 0.5**2)  # KL of two Gaussians that differ in their means only
    assert float(out["kl"]) == pytest.approx(exact, rel=0.15)
    assert float(out["kl"]) >= 0


def test_the_reference_kl_is_the_analytic_kl_of_the_policy_from_the_given_gaussian():
    learner, mb = learner_and_minibatch("cpu", 512)
    loc, scale = mb.get(("skill", "action")), mb.get(("skill", "scale"))  # the policy as it is (std 0.5)
    with_reference = mb.clone()
    with_reference.set(KL_REF_LOC, loc.clone())
    with_reference.set(KL_REF_SCALE, scale.clone())
    out = learner.loss(with_reference)
    assert float(out["kl"]) == pytest.approx(0.0, abs=1e-7)
    torch.testing.assert_close(out[POLICY_LOC], loc)  # this pass's Gaussian, for the next epoch
    torch.testing.assert_close(out[POLICY_SCALE], scale)
    ref_loc, ref_scale = loc.clone(), scale.clone()
    ref_loc[:, 0] += 0.2
    ref_scale[:, 0] = 0.8  # one dim of the reference moved and wider
    with_reference.set(KL_REF_LOC, ref_loc)
    with_reference.set(KL_REF_SCALE, ref_scale)
    # KL(N(m, 0.5) || N(m + 0.2, 0.8)), HORA's direction (the reverse is 0.39)
    exact = math.log(0.8 / 0.5) + (0.5**2 + 0.2**2) / (2 * 0.8**2) - 0.5
    assert float(learner.loss(with_reference)["kl"]) == pytest.approx(exact, rel=1e-4)
    # the collecting policy's estimate is still there, and is what "kl" is without a reference
    out = learner.loss(with_reference)
    assert float(out["kl_collect"]) == pytest.approx(float(learner.loss(mb.clone())["kl"]), abs=1e-7)


def test_previous_epoch_reference_is_each_rows_gaussian_from_the_epoch_before():
    """HORA's rule: the first epoch measures from the collecting policy; each later minibatch
    from the Gaussian the loss computed for the same rows one epoch earlier."""
    torch.manual_seed(0)
    learner, mb = learner_and_minibatch("cpu", 64)
    learner = PPOLearner(learner.loss.actor_network, learner.loss.critic_network.critic,
                         config=PPOConfig(minibatch_size=16, epochs=3, kl_reference="previous_epoch", lr=1e-2),
                         frames_per_batch=64, device="cpu")
    collecting = mb.get(("skill", "action")).clone()
    seen, fed = [], []
    step, schedule_step = learner.minibatch_step, learner.schedule.step

    def record(minibatch):
        row = step(minibatch)
        seen.append((minibatch.get("obs").clone(), minibatch.get(KL_REF_LOC).clone(), row[POLICY_LOC].clone(),
                     row["kl"]))
        return row

    learner.minibatch_step = record
    learner.schedule.step = lambda kl: fed.append(kl) or schedule_step(kl)
    learner.update(collected_batch(mb, reward=torch.randn(8, 8, 1)))
    assert len(seen) == 12 and len(fed) == 3
    obs = mb.get("obs")
    last = collecting.clone()  # each row's Gaussian mean as the loss last computed it
    for x, ref, policy, _ in seen:
        rows = torch.cdist(x, obs).argmin(1)  # the batch rows this minibatch holds
        torch.testing.assert_close(ref, last[rows])
        last[rows] = policy
    assert float(seen[0][3]) == pytest.approx(0.0, abs=1e-7)  # nothing has moved yet
    assert all(float(s[3]) > 0 for s in seen[1:])
    for epoch in range(3):
        torch.testing.assert_close(fed[epoch], torch.stack([s[3] for s in seen[4 * epoch:4 * epoch + 4]]).mean())


def test_kl_reference_is_checked():
    with pytest.raises(ValueError, match="kl_reference='epoch'; choose one of"):
        PPOConfig(kl_reference="epoch")
    with pytest.raises(TypeError, match="needs a single Gaussian action head"):
        gaussian_head(torch.distributions.Categorical(logits=torch.zeros(2, 3)))


def test_critic_loss_weighs_the_squared_error_as_hora():
    learner, mb = learner_and_minibatch("cpu", 256, normalize_value=False, clip_value=False, critic_coeff=4.0)
    out = learner.loss(mb.clone())
    value = learner.loss.critic_network(mb.clone()).get("state_value")
    expected = 0.5 * 4.0 * (value - mb.get("value_target")).pow(2).mean()  # HORA: a + 0.5·c·coef + ...
    torch.testing.assert_close(out["loss_critic"], expected)


def test_bounds_loss_penalises_only_means_beyond_the_bound():
    learner, mb = learner_and_minibatch("cpu", 256)
    assert learner.config.bounds_coeff == 1e-4  # HORA's
    actor = learner.loss.actor_network
    net = actor.module[0].module[0].module
    with torch.no_grad():
        net[-1].weight.mul_(0.1)  # means close to the bias
        net[-1].bias.copy_(torch.tensor([0.0, 0.0, 2.0, -3.0]))  # two dims beyond ±1.1
    loc = net(mb.get("obs"))
    expected = 1e-4 * (loc.abs() - 1.1).clamp_min(0).pow(2).sum(-1).mean()
    assert (loc[:, :2].abs() < 1.1).all()  # the first two dims alone would cost nothing
    out = learner.loss(mb.clone())
    torch.testing.assert_close(out["loss_bounds"], expected)
    net.zero_grad()
    out["loss_bounds"].backward()
    grad = net[-1].bias.grad
    assert grad[0] == 0 and grad[1] == 0 and grad[2] > 0 and grad[3] < 0  # pushes 2 down, -3 up


def test_adaptive_rate_steps_once_per_epoch_on_the_epochs_mean_kl():
    learner, mb = learner_and_minibatch("cpu", 64)
    learner = PPOLearner(learner.loss.actor_network, learner.loss.critic_network.critic,  # unwrap value norm
                         config=PPOConfig(minibatch_size=16, epochs=3), frames_per_batch=64, device="cpu")
    seen, fed = [], []
    step, schedule_step = learner.minibatch_step, learner.schedule.step
    learner.minibatch_step = lambda m: seen.append(step(m)["kl"]) or {"kl": seen[-1]}
    learner.schedule.step = lambda kl: fed.append(kl) or schedule_step(kl)
    learner.update(collected_batch(mb, reward=torch.zeros(8, 8, 1)))
    assert len(seen) == 12 and len(fed) == 3  # 3 epochs of 4 minibatches
    for epoch in range(3):
        torch.testing.assert_close(fed[epoch], torch.stack(seen[4 * epoch:4 * epoch + 4]).mean())


@pytest.mark.parametrize("exact", [True, False])
def test_exact_resume_resets_each_segment_and_the_other_mode_runs_through(tmp_path, exact):
    cfg = PPOConfig(lr=1e-3, epochs=1, minibatch_size=32, adaptive_kl=False)
    parts = _parts(8, 4, cfg)
    base = parts.env.base_env
    full_resets = []
    original = base._reset

    def counting_reset(td=None, **kw):
        if td is None or "_reset" not in td.keys():  # a fresh collector's reset, not an episode end
            full_resets.append(True)
        return original(td, **kw)

    base._reset = counting_reset
    loop = LoopConfig(total_frames=8 * 4 * 6, horizon=4, checkpoint_every=2, out_dir=str(tmp_path),
                      progress=False, exact_resume=exact)  # fmt: skip
    result = train(parts, loop)
    assert result.iterations == 6
    # exact: one fresh collector (a full reset) per 2-iteration segment; else one for the run
    assert len(full_resets) == (3 if exact else 1), len(full_resets)
    state = torch.load(tmp_path / "latest.pt", weights_only=True)
    assert state["iteration"] == 6 and state["exact_resume"] is exact


def test_value_clip_threshold_is_a_float_and_old_checkpoints_load():
    """The clip threshold lives outside the loss's state (a device buffer would cost a host
    sync per minibatch on CUDA); checkpoints that stored it as a buffer still load."""
    cfg = PPOConfig(minibatch_size=64, epochs=1)
    learner = _parts(8, 8, cfg).learner
    assert isinstance(learner.loss.clip_value, float) and learner.loss.clip_value == cfg.clip_epsilon
    state = learner.state_dict()
    assert "clip_value" not in state["loss"]
    state["loss"]["clip_value"] = torch.tensor(cfg.clip_epsilon)  # the older layout
    learner.load_state_dict(state)
    assert learner.loss.clip_value == cfg.clip_epsilon


@pytest.mark.parametrize("reference", [False, True])
def test_minibatch_step_reads_nothing_back_from_the_device(reference):
    learner, mb = learner_and_minibatch("cpu", 64)
    if reference:  # a minibatch of kl_reference="previous_epoch"
        mb.set(KL_REF_LOC, mb.get(("skill", "action")) + 0.1)
        mb.set(KL_REF_SCALE, mb.get(("skill", "scale")).clone())
    row = step_on_meta(learner, mb)
    assert {"loss_objective", "loss_critic", "grad_norm", "kl_approx", "kl", "kl_collect"} <= set(row)
    assert (POLICY_LOC in row) == reference


def test_cuda_graph_option_refuses_the_cpu():
    with pytest.raises(ValueError, match="cuda_graph needs a CUDA device"):
        learner_and_minibatch("cpu", 64, cuda_graph=True)


def test_running_mean_std_first_batch_sets_then_momentum_blends():
    from dexhier.objectives.value_norm import RunningMeanStd

    stats = RunningMeanStd(momentum=0.25)
    stats.update(torch.tensor([1.0, 3.0]))  # first batch: mean 2, var 1
    torch.testing.assert_close((stats.mean, stats.var), (torch.tensor(2.0), torch.tensor(1.0)))
    stats.update(torch.tensor([6.0, 6.0]))  # then lerp by the momentum: 2 + 0.25 * 4, 1 - 0.25
    torch.testing.assert_close((stats.mean, stats.var), (torch.tensor(3.0), torch.tensor(0.75)))
    x = torch.tensor([0.5, -2.0])
    torch.testing.assert_close(stats.denormalize(stats.normalize(x)), x)


@pytest.mark.parametrize("log_every, exact, stop_at", [(1, True, 3), (8, False, 4)])
def test_a_diverged_update_stops_the_run_before_a_checkpoint(tmp_path, log_every, exact, stop_at):
    """A non-finite loss (from iteration 3 on) stops training with a clear error, at the next
    log point (every iteration) or before the next checkpoint (iteration 4, with logs every 8),
    and no checkpoint is written after it: the one on disk keeps finite weights. The diverged
    row is logged first."""
    cfg = PPOConfig(lr=1e-3, epochs=1, minibatch_size=32, adaptive_kl=False)
    parts = _parts(8, 4, cfg)
    update = parts.learner.update
    calls = []

    def diverging(batch):
        calls.append(1)
        out = update(batch)
        if len(calls) >= 3:
            out["loss_objective"] = torch.tensor(float("nan"))
        return out

    parts.learner.update = diverging
    loop = LoopConfig(total_frames=8 * 4 * 8, horizon=4, checkpoint_every=2, log_every=log_every,
                      out_dir=str(tmp_path), progress=False, exact_resume=exact)  # fmt: skip
    logged = []

    class Logger:
        def log_metrics(self, row, step):
            logged.append(row)

    with pytest.raises(FloatingPointError, match=rf"diverged at iteration {stop_at}: loss_objective not finite.*latest.pt"):
        train(parts, loop, logger=Logger())
    if log_every == 1:
        assert logged[-1]["iteration"] == 3 and "loss_objective" not in logged[-1]  # NaN: logged as missing
    assert torch.load(tmp_path / "latest.pt", weights_only=True)["iteration"] == 2
    assert len(calls) == stop_at


def test_horas_constants_are_options_that_reach_the_loss_and_the_schedule():
    cfg = PPOConfig(minibatch_size=32, kl_lr_factor=2.0, bounds_limit=0.5)
    learner = _parts(4, 8, cfg).learner
    assert learner.schedule.factor == 2.0 and learner.loss.bounds == 0.5
    with pytest.raises(ValueError, match="kl_lr_factor must be > 1"):
        PPOConfig(kl_lr_factor=1.0)
    with pytest.raises(ValueError, match="bounds_limit must be > 0"):
        PPOConfig(bounds_limit=0.0)


@pytest.mark.parametrize("scope", ["batch", "minibatch"])
def test_advantages_are_standardised_over_the_batch_or_per_minibatch(scope):
    parts = _parts(4, 8, PPOConfig(minibatch_size=16, advantage_norm_scope=scope))
    collector = stage_collector(parts, frames_per_batch=32, total_frames=32)
    batch = next(iter(collector))
    collector.shutdown(close_env=False)
    adv = parts.learner.compute_advantage(batch).get("advantage")
    if scope == "batch":  # HORA: once over the collected batch; the loss leaves it as it is
        assert abs(adv.mean().item()) < 1e-5 and abs(adv.std().item() - 1) < 1e-4
        assert not parts.learner.loss.normalize_advantage
    else:  # the raw advantages; the loss standardises each minibatch
        assert abs(adv.std().item() - 1) > 1e-3 and parts.learner.loss.normalize_advantage
    with pytest.raises(ValueError, match="advantage_norm_scope"):
        PPOConfig(advantage_norm_scope="epoch")
