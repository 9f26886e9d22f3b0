"""HORA's input normalisation: exact running statistics, learnt in training passes only."""

from __future__ import annotations

import pytest
import torch

from dexhier.modules.obs_norm import ObsNormView, RunningObsNorm
from dexhier.modules.skill_teacher import (
    TeacherConfig,
    TeacherSkillNet,
    make_teacher_critic,
    make_teacher_skill,
)


def test_statistics_are_those_of_every_row_seen_and_outputs_are_clipped():
    torch.manual_seed(0)
    norm = RunningObsNorm(3)
    batches = [torch.randn(n, 3) * torch.tensor([1.0, 10.0, 0.1]) + 4.0 for n in (7, 50, 300)]
    with torch.enable_grad():
        for b in batches:
            norm(b)
    rows = torch.cat(batches)
    torch.testing.assert_close(norm.mean, rows.mean(0), rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(norm.var, rows.var(0, unbiased=False), rtol=1e-3, atol=1e-4)
    far = norm.mean + 100 * torch.sqrt(norm.var)
    with torch.no_grad():
        assert norm(far[None]).max().item() == pytest.approx(5.0)


def test_rollouts_and_frozen_copies_leave_the_statistics_alone():
    norm = RunningObsNorm(2)
    x = torch.randn(16, 2) + 3.0
    with torch.no_grad():  # a rollout
        norm(x)
    assert norm.mean.abs().max() == 0 and norm.count.item() == pytest.approx(1e-4)
    norm.eval()
    with torch.enable_grad():  # a frozen module in a graph with gradients (a distillation target)
        norm(x)
    assert norm.mean.abs().max() == 0


def test_teacher_actor_and_critic_normalise_their_proprioception():
    cfg = TeacherConfig()
    net = TeacherSkillNet(cfg)
    jp, jt = torch.rand(32, 3, 16) * 0.2 + 0.5, torch.rand(32, 3, 16) * 0.2 + 0.5
    with torch.enable_grad():
        net(jp, jt, torch.zeros(32, 3), torch.zeros(32, cfg.priv_dim))
    assert net.obs_norm.mean.shape == (cfg.proprio_dim,) and net.obs_norm.mean.min() > 0.4
    assert "obs_norm.mean" in net.state_dict()  # checkpointed with the network
    plain = TeacherSkillNet(TeacherConfig(normalize_obs=False))
    assert not any("obs_norm" in k for k in plain.state_dict())


def test_critic_reads_the_actors_statistics_and_learns_each_row_once():
    cfg = TeacherConfig()
    skill = make_teacher_skill(cfg)
    norm = skill.module.obs_norm
    critic = make_teacher_critic(cfg, obs_norm=norm)
    jp, jt = torch.rand(32, 3, 16) + 2.0, torch.rand(32, 3, 16) + 2.0
    args = (jp, jt, torch.zeros(32, 3), torch.zeros(32, cfg.priv_dim))
    with torch.enable_grad():
        skill.module(*args)  # the actor's pass learns the batch ...
        count, mean = norm.count.clone(), norm.mean.clone()
        critic.module(*args)  # ... the critic's pass of the same batch does not
    assert norm.count.item() == pytest.approx(32 + 1e-4) and torch.equal(norm.count, count)
    assert torch.equal(norm.mean, mean)
    view = critic.module.obs_norm
    assert isinstance(view, ObsNormView) and view.source is norm
    proprio = torch.cat([jp.flatten(1), jt.flatten(1)], -1)
    torch.testing.assert_close(view(proprio), norm.normalize(proprio))
    # without the actor's normaliser the critic keeps its own; a wrong module is refused
    assert isinstance(make_teacher_critic(cfg).module.obs_norm, RunningObsNorm)
    with pytest.raises(TypeError, match="RunningObsNorm"):
        make_teacher_critic(cfg, obs_norm=torch.nn.Identity())
