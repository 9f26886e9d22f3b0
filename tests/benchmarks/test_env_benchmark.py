"""The env benchmark compares like with like: same states, same (randomized) model."""

from __future__ import annotations

import torch

from dexhier.benchmarks.env_throughput import SimSnapshot, bench_physics_share, raw_sim_like
from dexhier.benchmarks.profile_env import convex_kernel_labels
from dexhier.envs import RotationConfig, RotationEnv
from dexhier.envs.sim import BATCHED_MODEL_FIELDS


def _env() -> RotationEnv:
    env = RotationEnv(RotationConfig(num_worlds=4, device="cpu"))
    env.set_seed(3)
    env.reset()
    return env


def test_physics_detour_then_restore_leaves_the_env_step_unchanged():
    plain, detour = _env(), _env()
    for env in (plain, detour):
        env._action.fill_(0.5)
    snap = SimSnapshot(detour.sim)
    snap.save()
    detour.sim.physics_step()  # the benchmark's physics-only run
    assert not torch.equal(detour.sim.data.qpos, plain.sim.data.qpos)
    snap.restore()
    plain._run_step()
    detour._run_step()
    torch.testing.assert_close(detour.sim.data.qpos, plain.sim.data.qpos, rtol=0, atol=1e-6)


def test_physics_share_times_both_parts():
    t_phys, t_env = bench_physics_share(_env(), device="cpu", warmup=1, iters=2)
    assert 0.0 < t_phys and 0.0 < t_env


def test_raw_baseline_simulates_the_envs_randomized_model():
    env = _env()  # its reset drew per-world friction, masses, gains
    raw = raw_sim_like(env)
    assert not torch.equal(env.sim.model.geom_friction, env.sim.nominal["geom_friction"])
    for name in BATCHED_MODEL_FIELDS:
        torch.testing.assert_close(getattr(raw.model, name), getattr(env.sim.model, name), rtol=0, atol=0)


def test_profile_names_the_convex_kernels_by_geom_pair():
    env = _env()
    env.sim.physics_step()  # builds the narrow-phase kernels of this scene
    labels = convex_kernel_labels()
    # hand boxes and fingertip capsules against the object's hull go through GJK/EPA
    assert {"BOX-MESH", "CAPSULE-MESH"} <= set(labels.values())
    assert all(name.startswith("ccd_kernel_builder__locals__ccd_kernel_") for name in labels)
