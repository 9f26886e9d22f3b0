"""A user's own object (``ObjectSpec``): from a mesh file into the scene, the grasp cache, the
renderer and the physics; bad meshes fail early with what was wrong."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from helpers.scenes import object_scene, random_states, reference_depth, scene_batch

from dexhier.config import dataclass_from
from dexhier.envs import RotationConfig, RotationEnv, SceneConfig
from dexhier.envs.grasp_cache import GraspCache
from dexhier.envs.objects import ObjectSpec
from dexhier.render import (
    CameraConfig,
    DepthRenderer,
    DepthRendererConfig,
    OccluderSet,
    depth_metrics,
    sample_surface_points,
)


def _ring() -> trimesh.Trimesh:
    return trimesh.creation.annulus(r_min=0.015, r_max=0.032, height=0.03, sections=48)


def _torus() -> trimesh.Trimesh:
    return trimesh.creation.torus(major_radius=0.024, minor_radius=0.011, major_sections=48, minor_sections=24)


@pytest.fixture(scope="module")
def ring_file(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("user") / "ring.stl"
    _ring().export(path)
    return str(path)


def test_user_object_beside_a_builtin_builds_steps_renders_and_holds(ring_file) -> None:
    spec = ObjectSpec("ring", mesh=ring_file, nominal_size=0.064, scales=(1.0,), grasps_per_variant=3,
                      grasp_worlds=48)
    env = RotationEnv(RotationConfig(num_worlds=4, scene=SceneConfig(objects=("tennis_ball",), user_objects=(spec,)),
                                     depth=True, seed=1))
    assert [v.mesh_name for v in env.scene.variants] == ["tennis_ball_s0", "tennis_ball_s1", "tennis_ball_s2", "ring_s0"]
    cache = GraspCache.load(spec.grasp_cache_path())  # generated beside the mesh file
    assert spec.grasp_cache_path().parent == Path(ring_file).parent
    assert list(cache.grasps) == ["ring_s0"] and len(cache.grasps["ring_s0"]) == 3
    ring_worlds = (env.sim.variant_ids == 3).nonzero()[:, 0]
    td = env.reset()
    td["action"] = torch.zeros(4, 16)
    td = env.step(td)["next"]
    assert td["depth"][ring_worlds].gt(0).sum() > 100  # the camera sees it
    # a second env reads the cache instead of generating again, and its grasps hold the ring
    held = RotationEnv(RotationConfig(num_worlds=6, scene=SceneConfig(objects=(), user_objects=(spec,)), seed=2))
    assert torch.equal(held.grasps.table[0, :3].cpu(), torch.as_tensor(cache.grasps["ring_s0"]))
    td = held.reset()
    start_z = held.sim.object_pose()[0][:, 2].clone()
    for _ in range(5):  # targets held still
        td["action"] = torch.zeros(6, 16)
        td = held.step(td)["next"]
    z = held.sim.object_pose()[0][:, 2]
    assert bool(((z > held.config.drop_height) & (z > start_z - 0.01)).any()), (start_z, z)


@pytest.mark.parametrize("make", [_ring, _torus], ids=["ring", "torus"])
def test_user_mesh_renders_its_true_surface(make) -> None:
    spec = ObjectSpec("thing", mesh=make(), nominal_size=0.07, grasp_cache="/nonexistent/unused.npz")
    mesh = spec.asset().scaled(1.0)[0]
    cam = CameraConfig()
    scene = object_scene(mesh, camera=cam)
    r = DepthRenderer(num_worlds=6, samples=[sample_surface_points(mesh, 1024)], occluders=OccluderSet.empty(),
                      config=DepthRendererConfig(camera=cam))
    qpos = random_states(scene, 6, seed=2)
    b = scene_batch(scene, qpos)
    depth = r.render(None, None, b.obj_pos, b.obj_quat, torch.zeros(6, dtype=torch.int32)).numpy()[:, 0]
    m = depth_metrics(depth, reference_depth(scene, qpos, r.camera))
    assert m["iou"] >= 0.9 and m["median_abs_err_mm"] <= 2.0 and m["interior_holes"] == 0, m


def test_cli_mapping_builds_the_same_spec(ring_file) -> None:
    omegaconf = pytest.importorskip("omegaconf")
    node = omegaconf.OmegaConf.create({"objects": ["tennis_ball"], "user_objects": [
        {"name": "ring", "mesh": ring_file, "nominal_size": 0.064, "scales": [0.95, 1.05]}]})
    cfg = dataclass_from(SceneConfig, node)
    want = ObjectSpec("ring", mesh=ring_file, nominal_size=0.064, scales=(0.95, 1.05))
    assert cfg.user_objects == (want,) and cfg.user_objects[0].mesh == ring_file
    assert cfg.object_names == ("tennis_ball", "ring")
    with pytest.raises(ValueError, match="no option"):
        dataclass_from(SceneConfig, {"user_objects": [{"name": "ring", "mesh": ring_file, "size": 0.06}]})


def _write(tmp_path, name: str, mesh: trimesh.Trimesh) -> str:
    path = tmp_path / name
    mesh.export(path)
    return str(path)


def test_bad_meshes_fail_early_with_the_reason(tmp_path) -> None:
    open_box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    open_box.update_faces(np.arange(len(open_box.faces)) > 1)  # one side removed
    cases = {
        "not watertight": (_write(tmp_path, "open.stl", open_box), {}),
        "degenerate": (_write(tmp_path, "flat.stl", trimesh.creation.box(extents=(1.0, 1.0, 1e-5))), {}),
    }
    for match, (path, extra) in cases.items():
        with pytest.raises(ValueError, match=match):
            ObjectSpec("bad", mesh=path, **extra).asset()
    garbage = tmp_path / "garbage.obj"
    garbage.write_bytes(b"\x00\x01 this is no mesh \xff")
    with pytest.raises(ValueError, match="(cannot read|no triangles)"):
        ObjectSpec("bad", mesh=str(garbage)).asset()
    with pytest.raises(FileNotFoundError, match="does not exist"):
        ObjectSpec("bad", mesh=str(tmp_path / "missing.obj")).asset()
    ring = _write(tmp_path, "ring.obj", _ring())
    with pytest.raises(ValueError, match="2-12 cm"):
        ObjectSpec("big", mesh=ring, nominal_size=0.5)  # metres: half a metre is no hand object
    with pytest.raises(ValueError, match="built-in"):
        ObjectSpec("apple", mesh=ring)
    with pytest.raises(ValueError, match="grasp_cache"):
        ObjectSpec("ring", mesh=_ring())  # in memory: nowhere to keep its grasps
    with pytest.raises(ValueError, match="duplicate"):
        SceneConfig(objects=(), user_objects=(ObjectSpec("a", mesh=ring), ObjectSpec("a", mesh=ring)))
