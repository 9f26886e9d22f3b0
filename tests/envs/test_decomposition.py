"""A non-convex user object as a convex decomposition (``ObjectSpec(collision="decompose")``):
the parts and their cache, the errors, the scene's geoms and inertia, and a torus whose hole
stays open to a fingertip (a single convex hull fills it)."""

from __future__ import annotations

import copy
import dataclasses
import sys
from pathlib import Path

import mujoco
import mujoco_warp as mjw
import numpy as np
import pytest
import torch
import trimesh
from helpers.scenes import object_scene

from dexhier.envs import ObjectSpec, RotationConfig, RotationEnv, SceneConfig, build_scene
from dexhier.envs.decomposition import (
    DecompositionConfig,
    cached_decomposition,
    check_parts,
    decomposition_key,
)
from dexhier.envs.grasp_cache import GraspCache
from dexhier.envs.objects import MAX_HULL_VERTICES
from dexhier.envs.randomization import DomainRandomizer, RandomizationConfig
from dexhier.envs.scene import OBJECT_MASS, PARK_OFFSET, VARIANT_FIELDS, true_inertial
from dexhier.envs.sim import DECOMPOSED_NJMAX, NJMAX, BatchedSim, SimConfig
from dexhier.render import depth_metrics, raycast_depth

pytest.importorskip("coacd")


def torus() -> trimesh.Trimesh:
    """A torus whose hole (18 mm radius at 7 cm) a fingertip (12 mm radius) passes through."""
    return trimesh.creation.torus(major_radius=0.028, minor_radius=0.009, major_sections=32, minor_sections=16)


@pytest.fixture(scope="module")
def torus_file(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("decomp") / "torus.stl"
    torus().export(path)
    return str(path)


@pytest.fixture(scope="module")
def scene(torus_file):
    """A decomposed torus, the same torus as one hull, and a sphere, in one scene."""
    dec = ObjectSpec("torus", mesh=torus_file, collision="decompose", scales=(1.0,))
    hull = ObjectSpec("torus_hull", mesh=torus_file, scales=(1.0,))
    return build_scene(SceneConfig(objects=("tennis_ball",), user_objects=(dec, hull), scale_jitter=0.0))


def test_parts_are_cached_beside_the_mesh_and_keyed_by_mesh_and_settings(torus_file, scene, monkeypatch):
    spec = ObjectSpec("torus", mesh=torus_file, collision="decompose", scales=(1.0,))
    path = spec.decomposition_cache_path()
    assert path == Path(torus_file).with_name("torus.torus.parts.npz") and path.exists()  # the scene made it
    parts = scene.assets["torus"].parts
    assert 2 <= len(parts) <= spec.decomposition.max_parts
    assert all(4 <= len(p) <= MAX_HULL_VERTICES for p in parts)
    monkeypatch.setitem(sys.modules, "coacd", None)  # CoACD gone: the cache still serves
    again = spec.asset().parts
    assert all(np.array_equal(a, b) for a, b in zip(parts, again, strict=True))
    other = ObjectSpec("torus", mesh=torus_file, collision="decompose", decomposition=DecompositionConfig(seed=1))
    with pytest.raises(ImportError, match=r"dexhier\[decompose\]"):  # other settings: decompose again
        other.asset()
    mesh = spec.asset().mesh
    assert decomposition_key(mesh, DecompositionConfig()) != decomposition_key(mesh, DecompositionConfig(seed=1))
    in_memory = ObjectSpec("ring", mesh=torus(), grasp_cache="/data/ring.grasps.npz", collision="decompose")
    assert in_memory.decomposition_cache_path() == Path("/data/ring.parts.npz")


def test_too_many_or_degenerate_parts_and_bad_options_fail_clearly(tmp_path):
    mesh = torus()
    box = trimesh.creation.box(extents=(0.01, 0.01, 0.01)).vertices
    with pytest.raises(ValueError, match="more than max_parts=2"):
        check_parts((box, box + 0.01, box + 0.02), mesh, DecompositionConfig(max_parts=2), name="t")
    flat = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0.01, 0.01, 1e-9]])
    with pytest.raises(ValueError, match="part 1 of 2 is degenerate"):
        check_parts((box, flat), mesh, DecompositionConfig(), name="t")
    # a cache file holding such parts is checked too
    path = tmp_path / "t.parts.npz"
    np.savez(path, key=decomposition_key(mesh, DecompositionConfig()), vertices=np.concatenate([box, flat]),
             counts=np.array([8, 4]))
    with pytest.raises(ValueError, match="degenerate"):
        cached_decomposition(mesh, DecompositionConfig(), path, name="t")
    with pytest.raises(ValueError, match="max_parts must be in"):
        DecompositionConfig(max_parts=100)
    with pytest.raises(ValueError, match="threshold"):
        DecompositionConfig(threshold=0.0)
    with pytest.raises(ValueError, match="collision must be one of"):
        ObjectSpec("t", mesh="/data/t.obj", collision="vhacd")
    spec = ObjectSpec.from_mapping({"name": "t", "mesh": "/data/t.obj", "collision": "decompose",
                                    "decomposition": {"max_parts": 8}})
    assert spec.decomposition == DecompositionConfig(max_parts=8)
    with pytest.raises(ValueError, match="no option"):
        ObjectSpec.from_mapping({"name": "t", "mesh": "/data/t.obj", "decomposition": {"parts": 8}})


def test_scene_has_a_geom_per_part_the_unused_parked_and_the_true_inertia(scene):
    m, dec = scene.mjm, scene.assets["torus"]
    names = [v.object_name for v in scene.variants]
    v_dec, v_hull, v_ball = names.index("torus"), names.index("torus_hull"), names.index("tennis_ball")
    parts = len(dec.parts)
    assert scene.geom_slots == (*(("mesh", k) for k in range(parts)), ("sphere", 0))
    assert (m.geom_bodyid[scene.object_geoms] == scene.object_body).all()
    assert (m.geom_type[scene.object_geoms[:parts]] == mujoco.mjtGeom.mjGEOM_MESH).all()
    assert scene.variant_live.sum(axis=1).tolist() == [1, 1, 1, parts, 1]
    assert scene.variants[v_dec].parts == parts and scene.variants[v_hull].parts == 1
    for name, _ in VARIANT_FIELDS:  # every variant has a row for every object geom
        assert len(scene.variant_rows[name]) == scene.num_variants
    pos = scene.variant_rows["geom_pos"]
    for v in range(scene.num_variants):
        np.testing.assert_array_equal(pos[v][~scene.variant_live[v]], [PARK_OFFSET] * int((~scene.variant_live[v]).sum()))
        assert (np.linalg.norm(pos[v][scene.variant_live[v]], axis=1) < 0.05).all()
    dataid = scene.variant_rows["geom_dataid"][v_dec, :parts]
    assert len(set(dataid.tolist())) == parts  # one mesh asset per part
    # body inertia: the true torus's (the hole is empty), not the hull's (a filled disc)
    mesh = dec.scaled(scene.variants[v_dec].scale)[0]
    com, _ = true_inertial(mesh, OBJECT_MASS)
    want = np.sort(mesh.principal_inertia_components * OBJECT_MASS / mesh.volume)
    rows = scene.variant_rows
    np.testing.assert_allclose(np.sort(rows["body_inertia"][v_dec]), want, rtol=1e-6)
    np.testing.assert_allclose(rows["body_ipos"][v_dec], com, atol=1e-9)
    assert rows["body_mass"][v_dec] == pytest.approx(OBJECT_MASS)
    assert np.max(rows["body_inertia"][v_hull]) < 0.85 * np.max(want)
    parts_volume = sum(trimesh.convex.convex_hull(p).volume for p in dec.parts)
    assert parts_volume > dec.mesh.volume  # the parts overlap or fill: summing them would be wrong
    for v in (v_dec, v_hull, v_ball):  # classic MuJoCo steps every variant
        model = scene.use_variant(v, copy.copy(m))
        d = mujoco.MjData(model)
        mujoco.mj_step(model, d)
        assert np.isfinite(d.qpos).all()


def _into_the_hole(scene, depth: float = 0.003) -> tuple[np.ndarray, int]:
    """qpos that puts the torus's hole over the index fingertip, the torus's axis along the
    tip capsule's, so that the tip's end pokes ``depth`` past the torus's lower face into the
    hole (where a hull has a flat face); and that tip's geom id."""
    m = scene.mjm
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    tip = int(scene.fingertip_geoms[0])
    axis = d.geom_xmat[tip].reshape(3, 3)[:, 2].copy()
    half_thickness = 0.5 * float(scene.assets["torus"].mesh.extents[2])
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, axis)
    qpos = m.qpos0.copy()
    a = scene.object_qpos
    qpos[a:a + 3] = d.site_xpos[scene.fingertip_sites[0]] + (half_thickness - depth) * axis
    qpos[a + 3:a + 7] = quat
    return qpos, tip


def test_a_fingertip_in_the_torus_hole_touches_a_hull_not_the_parts(scene):
    """Would fail with a single convex hull: the hull fills the hole, the decomposition keeps
    it open, in classic MuJoCo and in MuJoCo Warp."""
    names = [v.object_name for v in scene.variants]
    v_dec, v_hull = names.index("torus"), names.index("torus_hull")
    qpos, tip = _into_the_hole(scene)
    gaps = {}
    for v in (v_dec, v_hull):
        model = scene.use_variant(v, copy.copy(scene.mjm))
        d = mujoco.MjData(model)
        d.qpos[:] = qpos
        mujoco.mj_forward(model, d)
        live = scene.object_geoms[scene.variant_live[v]]
        gaps[v] = min(mujoco.mj_geomDistance(model, d, tip, int(g), 0.05, None) for g in live)
    assert gaps[v_dec] > 0.003, gaps  # clear of every part by millimetres
    assert gaps[v_hull] < -0.002, gaps  # inside the hull's flat face
    sim = BatchedSim(scene, SimConfig(num_worlds=2), variant_ids=np.array([v_dec, v_hull]))
    assert sim.njmax == DECOMPOSED_NJMAX > NJMAX
    q = torch.as_tensor(qpos, dtype=torch.float32).expand(2, -1).clone()
    sim.reset_worlds(torch.ones(2, dtype=torch.bool), q, q[:, :16])
    sim.kinematics()
    mjw.collision(sim.m, sim.d)
    touching = sim.geom_contacts(torch.tensor([tip]), scene.object_geoms, max_dist=0.0)[:, 0]
    assert touching.tolist() == [False, True]


def annulus() -> trimesh.Trimesh:
    return trimesh.creation.annulus(r_min=0.015, r_max=0.032, height=0.03, sections=32)


def _true_surface_reference(env, w: int) -> np.ndarray:
    """Ray-cast depth of world ``w``'s object as its true (render) mesh, hidden where a hand
    geom is nearer: the object's true surface cast alone, and the hand cast with the object's
    collision parts made invisible (``mj_ray`` skips them)."""
    scene, sim, cam = env.scene, env.sim, env.camera.renderer.camera
    v = int(sim.variant_ids[w])
    var = scene.variants[v]
    qpos = sim.data.qpos[w].double().numpy()
    a = scene.object_qpos
    obj = object_scene(scene.assets[var.object_name].scaled(var.scale)[0])
    view = {"cam_pos": cam.pos[w].numpy(), "cam_rot": cam.rot[w].numpy(), "intrinsics": cam.intrinsics[w].numpy(),
            "height": cam.config.height, "width": cam.config.width}
    d = mujoco.MjData(obj.model)
    d.qpos[:] = qpos[a:a + 7]
    mujoco.mj_kinematics(obj.model, d)
    surface = raycast_depth(obj.model, d, object_geoms=obj.object_geoms, **view)
    hand_model = scene.use_variant(v, copy.copy(scene.mjm))
    hand_model.geom_rgba[scene.object_geoms, 3] = 0.0
    hand_model.geom_rgba[scene.hand_geoms, 3] = 1.0
    d = mujoco.MjData(hand_model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(hand_model, d)
    hand = raycast_depth(hand_model, d, object_geoms=scene.hand_geoms, **view)
    return np.where((surface > 0) & ((hand == 0) | (surface < hand)), surface, 0.0).astype(np.float32)


def test_decomposed_torus_and_annulus_build_step_render_and_hold(torus_file, scene, tmp_path):
    ring = str(tmp_path / "ring.obj")
    annulus().export(ring)
    # the torus as in ``scene``, whose build left its parts in the cache: only the ring decomposes
    specs = tuple(ObjectSpec(name, mesh=path, collision="decompose", scales=(1.0,), grasps_per_variant=2,
                             grasp_worlds=32)
                  for name, path in (("torus", torus_file), ("ring", ring)))
    cfg = RotationConfig(num_worlds=4, scene=SceneConfig(objects=(), user_objects=specs), depth=True, seed=3)
    env = RotationEnv(cfg)  # decomposes both, generates their grasps on the CPU
    for spec in specs:
        assert spec.decomposition_cache_path().exists() and spec.grasp_cache_path().exists()
        assert GraspCache.load(spec.grasp_cache_path()).settings["user_object"]["collision"] == "decompose"
    assert all(v.decomposed and v.parts >= 2 for v in env.scene.variants)
    td = env.reset()
    start_z = env.sim.object_pose()[0][:, 2].clone()
    for _ in range(3):  # targets held still
        td["action"] = torch.zeros(4, 16)
        td = env.step(td)["next"]
    z = env.sim.object_pose()[0][:, 2]
    held = (z > cfg.drop_height) & (z > start_z - 0.01)
    assert int(env.fault_count) == 0
    assert {int(env.sim.variant_ids[w]) for w in held.nonzero()[:, 0]} == {0, 1}, (start_z, z)  # each one holds
    depth = td["depth"][:, 0].numpy()
    for w in range(4):
        m = depth_metrics(depth[w], _true_surface_reference(env, w))
        assert m["ref_pixels"] > 100 and m["iou"] >= 0.9 and m["median_abs_err_mm"] <= 2.0, (w, m)


def test_randomization_reaches_every_part(scene):
    """Friction is drawn per world for every geom, so for each part of a decomposition; the
    mass and inertia are drawn for the one object body."""
    v_dec = [v.object_name for v in scene.variants].index("torus")
    sim = BatchedSim(scene, SimConfig(num_worlds=2), variant_ids=np.array([v_dec, v_dec]))
    rand = DomainRandomizer(sim, RandomizationConfig(), control_dt=0.05)
    rand.randomize(torch.ones(2, dtype=torch.bool), torch.Generator().manual_seed(0))
    parts = torch.as_tensor(scene.object_geoms[scene.variant_live[v_dec]])
    friction = sim.model.geom_friction[:, parts, 0]
    torch.testing.assert_close(friction, rand.priv[:, 1:2].expand_as(friction))
    torch.testing.assert_close(sim.model.body_mass[:, scene.object_body], rand.priv[:, 0])


def test_only_a_scene_with_a_decomposition_gets_more_contact_room(scene):
    from dexhier.envs.sim import DECOMPOSED_NCONMAX, NCONMAX

    builtin = BatchedSim(build_scene(SceneConfig(objects=("tennis_ball", "cylinder_square"))), SimConfig(num_worlds=2))
    assert (builtin.nconmax, builtin.njmax) == (NCONMAX, NJMAX) == (40, 192)
    decomposed = BatchedSim(scene, SimConfig(num_worlds=2))
    assert (decomposed.nconmax, decomposed.njmax) == (DECOMPOSED_NCONMAX, DECOMPOSED_NJMAX)


def test_the_grasps_of_a_decomposed_object_are_keyed_by_its_parts(torus_file, monkeypatch):
    from dexhier.envs import grasps

    spec = ObjectSpec("torus", mesh=torus_file, collision="decompose", scales=(1.0,))
    cfg = SceneConfig()
    key = grasps._user_object_key(spec, cfg)
    real_asset = ObjectSpec.asset

    def shifted(self, **kw):
        asset = real_asset(self, **kw)
        return dataclasses.replace(asset, parts=tuple(p + 1e-4 for p in asset.parts))

    monkeypatch.setattr(ObjectSpec, "asset", shifted)
    assert grasps._user_object_key(spec, cfg)["parts_crc"] != key["parts_crc"]
    assert {k: v for k, v in grasps._user_object_key(spec, cfg).items() if k != "parts_crc"} == {
        k: v for k, v in key.items() if k != "parts_crc"}
