"""Type-grouped narrow-phase candidates: same contacts, only for the simulations that ask."""

from __future__ import annotations

import mujoco_warp
import pytest
import torch
from mujoco_warp._src import collision_driver
from mujoco_warp._src.types import GeomType

from dexhier.benchmarks.env_throughput import SimSnapshot
from dexhier.envs import RotationConfig, RotationEnv, SceneConfig, narrowphase
from dexhier.envs.sim import BATCHED_MODEL_FIELDS


def _env(group: bool) -> RotationEnv:
    env = RotationEnv(RotationConfig(num_worlds=6, device="cpu", scene=SceneConfig(group_candidates=group)))
    env.set_seed(3)
    env.reset()
    env._action.fill_(0.3)
    return env


def _contacts(env: RotationEnv) -> list:
    d = env.sim.d
    n = int(d.nacon.numpy()[0])
    geoms = map(tuple, d.contact.geom.numpy()[:n].tolist())
    return sorted(zip(d.contact.worldid.numpy()[:n].tolist(), geoms, strict=True))


def test_the_sort_groups_candidates_by_pair_type_and_only_for_registered_sims(monkeypatch):
    seen = {}
    original = narrowphase.sort_candidates_by_pair_type

    def spy(m, d, ctx):
        original(m, d, ctx)
        n = int(d.ncollision.numpy()[0])
        gtype = m.geom_type.numpy()
        pairs = ctx.collision_pair.numpy()[:n]
        seen.setdefault(id(d), []).append([(GeomType(gtype[a]), GeomType(gtype[b])) for a, b in pairs])

    monkeypatch.setattr(narrowphase, "sort_candidates_by_pair_type", spy)
    plain, grouped = _env(False), _env(True)
    plain._run_step()
    grouped._run_step()
    assert id(plain.sim.d) not in seen and id(grouped.sim.d) in seen
    for types in seen[id(grouped.sim.d)]:
        runs = [t for i, t in enumerate(types) if i == 0 or t != types[i - 1]]
        assert len(runs) == len(set(runs)), f"pair types not contiguous: {runs}"
    assert getattr(collision_driver._narrowphase, "_dexhier_grouped", False)


def test_grouped_candidates_refuse_an_unchecked_mujoco_warp(monkeypatch):
    monkeypatch.setattr(mujoco_warp, "__version__", "9.9.9")
    with pytest.raises(RuntimeError, match="group_candidates=False"):
        _env(True)


def test_grouped_candidates_in_a_captured_substep(device):
    # on CUDA the substep is a CUDA graph (capture returns the plain call on the CPU)
    n = 512 if device == "cuda" else 8
    envs = [RotationEnv(RotationConfig(num_worlds=n, device=device, scene=SceneConfig(group_candidates=g)))
            for g in (False, True)]
    steps = []
    for env in envs:
        env.set_seed(3)
        env.reset()
        m, d = env.sim.m, env.sim.d
        steps.append(env.sim.capture(lambda m=m, d=d: mujoco_warp.step(m, d)))  # one substep
    src, dst = envs[0].sim, envs[1].sim
    for name in SimSnapshot.FIELDS:  # the same start state: everything a step reads
        getattr(dst.data, name).copy_(getattr(src.data, name))
    for name in BATCHED_MODEL_FIELDS:
        getattr(dst.model, name).copy_(getattr(src.model, name))
    for step in steps:
        step()
    if device == "cuda":
        torch.cuda.synchronize()
    assert len(_contacts(envs[0])) > 0 and _contacts(envs[1]) == _contacts(envs[0])
    # the same contacts enter the solver in another order: equal up to float summation order
    # (a contact-rich grasp amplifies that roundoff over later steps, so compare one substep)
    torch.testing.assert_close(dst.data.qpos, src.data.qpos, rtol=0, atol=1e-5)
    torch.testing.assert_close(dst.data.qvel, src.data.qvel, rtol=0, atol=1e-3)


def test_grouping_defaults_on_for_cuda_only_and_an_explicit_choice_wins():
    assert SceneConfig().groups_candidates("cuda:0") and not SceneConfig().groups_candidates("cpu")
    assert not SceneConfig(group_candidates=False).groups_candidates("cuda")
    assert SceneConfig(group_candidates=True).groups_candidates("cpu")
