"""The grasp cache: file format, sampler, generator, and that shipped grasps hold."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dexhier.envs.config import HAND_CENTRE
from dexhier.envs.grasp_cache import DEFAULT_CACHE, GraspCache, GraspSampler, set_grasp_qpos
from dexhier.envs.grasps import GraspGenConfig, generate_grasps, validate_grasps
from dexhier.envs.objects import ALL_OBJECTS
from dexhier.envs.scene import SceneConfig, build_scene
from dexhier.envs.sim import BatchedSim, SimConfig


def test_shipped_grasps_hold_for_two_seconds():
    """≥ 90 % of shipped grasps (3 per variant, every object) keep the object for 2 s."""
    scene = build_scene(SceneConfig(objects=ALL_OBJECTS))
    per = 3
    ids = np.repeat(np.arange(scene.num_variants), per)
    sim = BatchedSim(scene, SimConfig(num_worlds=len(ids)), variant_ids=ids)
    cache = GraspCache.load(DEFAULT_CACHE)
    rng = np.random.default_rng(0)
    picks = []
    for v in ids:
        rows = cache.grasps[scene.variants[v].mesh_name]
        picks.append(rows[rng.integers(len(rows))])
    qpos = set_grasp_qpos(sim.qpos0.expand(len(ids), -1).clone(), torch.as_tensor(np.stack(picks)), scene.object_qpos)
    sim.reset_worlds(torch.ones(len(ids), dtype=torch.bool), qpos, qpos[:, :16])
    for _ in range(40):  # 40 control steps = 2 s
        sim.physics_step()
    pos, _ = sim.object_pose()
    centre = torch.tensor(HAND_CENTRE)
    held = (pos[:, 2] > 0.52) & ((pos[:, :2] - centre[:2]).norm(dim=-1) < 0.12) & ~sim.faults()
    assert held.float().mean().item() >= 0.9, held.float().mean().item()
    print(f"held {held.float().mean().item():.3f}")


def test_cache_covers_every_object_at_the_scene_scales():
    cache = GraspCache.load(DEFAULT_CACHE)
    scene = build_scene(SceneConfig(objects=ALL_OBJECTS))
    sampler = GraspSampler(cache, scene, torch.device("cpu"))
    assert (sampler.counts >= 100).all()
    g = sampler.sample(torch.arange(scene.num_variants), torch.Generator().manual_seed(0))
    assert g.shape == (scene.num_variants, 23)
    torch.testing.assert_close(g[:, 19:].norm(dim=-1), torch.ones(scene.num_variants), atol=1e-5, rtol=0)
    assert {"generator", "attempts", "device"} <= set(cache.settings)


def test_sampler_errors_name_the_fix(tmp_path):
    scene = build_scene(SceneConfig(objects=("apple",)))
    cache = GraspCache.load(DEFAULT_CACHE)
    partial = GraspCache({k: v for k, v in cache.grasps.items() if k != "apple_s1"}, cache.scales, {})
    with pytest.raises(KeyError, match="apple_s1.*regenerate"):
        GraspSampler(partial, scene, torch.device("cpu"))
    other = build_scene(SceneConfig(objects=("apple",), seed=5))
    with pytest.raises(ValueError, match="scale"):
        GraspSampler(cache, other, torch.device("cpu"))
    with pytest.raises(FileNotFoundError, match="dexhier.envs.grasps"):
        GraspCache.load(tmp_path / "missing.npz")


def test_generator_runs_and_round_trips(tmp_path):
    cfg = GraspGenConfig(per_variant=1, max_rounds=4, settle_steps=10, min_tip_contacts=1)
    cache = generate_grasps(SceneConfig(objects=("tennis_ball",)), cfg, num_worlds=12, device="cpu", progress=False)
    assert {k: len(v) for k, v in cache.grasps.items()} == {f"tennis_ball_s{i}": 1 for i in range(3)}
    path = tmp_path / "g.npz"
    cache.save(path)
    back = GraspCache.load(path)
    for k in cache.grasps:
        np.testing.assert_array_equal(back.grasps[k], cache.grasps[k])
        assert back.scales[k] == cache.scales[k]
    assert back.settings["generator"]["per_variant"] == 1


def test_validation_keeps_holding_grasps_and_drops_the_rest():
    cache = GraspCache.load(DEFAULT_CACHE)
    rows = cache.grasps["apple_s0"][:3].copy()
    rows[1, 18] = 0.45  # object released below the palm: it cannot be held
    small = GraspCache({"apple_s0": rows, "apple_s1": cache.grasps["apple_s1"][:1],
                        "apple_s2": cache.grasps["apple_s2"][:1]},
                       {k: cache.scales[k] for k in ("apple_s0", "apple_s1", "apple_s2")}, cache.settings)
    out = validate_grasps(small, SceneConfig(objects=("apple",)), hold_steps=5, drop_height=0.52,
                          drop_depth=0.04, drop_radius=0.12, batch=8, device="cpu", progress=False)
    kept = out.grasps["apple_s0"]
    assert len(kept) == 2 and not (kept[:, 18] < 0.5).any()
    assert out.settings["validated"]["of"] == 5


def test_validate_cli_samples_and_takes_the_physics_switches(tmp_path, capsys):
    from dexhier.envs.grasps import main

    out = tmp_path / "checked.npz"
    main(["--validate", str(DEFAULT_CACHE), "--objects", "tennis_ball", "--sample", "2", "--hold-steps", "3",
          "--device", "cpu", "--num-worlds", "8", "--no-multiccd", "--no-self-collision", "--hull-vertices", "32",
          "--no-round-primitives", "--out", str(out)])
    checked = GraspCache.load(out)
    v = checked.settings["validated"]
    assert v["of"] == 6 and v["multiccd"] is False and v["self_collision"] is False  # 2 grasps x 3 scales
    assert v["hull_vertices"] == 32 and v["round_primitives"] is False and v["objects"] == ["tennis_ball"]
    assert "kept" in capsys.readouterr().out
    # the shipped cache's own check is kept as the last of the earlier ones
    assert checked.settings["validated_before"][-1] == GraspCache.load(DEFAULT_CACHE).settings["validated"]
