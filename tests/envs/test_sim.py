"""Batched MuJoCo Warp simulation: parity with classic MuJoCo, resets, faults, randomization."""

from __future__ import annotations

from collections import Counter

import mujoco
import numpy as np
import pytest
import torch

from dexhier.envs.grasp_cache import DEFAULT_CACHE, GraspCache, set_grasp_qpos
from dexhier.envs.randomization import DomainRandomizer, RandomizationConfig
from dexhier.envs.scene import SceneConfig, build_scene
from dexhier.envs.sim import BatchedSim, SimConfig

N = 6


@pytest.fixture(scope="module")
def scene():
    return build_scene(SceneConfig(objects=("tennis_ball", "cylinder_square")))


@pytest.fixture()
def sim(scene):
    return BatchedSim(scene, SimConfig(num_worlds=N))


def _cached_grasp_qpos(sim, per_variant: int) -> torch.Tensor:
    """Each world at one of the first ``per_variant`` shipped grasps of its variant."""
    cache, scene = GraspCache.load(DEFAULT_CACHE), sim.scene
    ids = sim.variant_ids.tolist()
    rows = np.stack([cache.grasps[scene.variants[v].mesh_name][k % per_variant] for k, v in enumerate(ids)])
    return set_grasp_qpos(sim.qpos0.expand(len(ids), -1).clone(), torch.as_tensor(rows), scene.object_qpos)


def test_parity_with_classic_mujoco(scene, sim):
    """12 substeps (0.1 s) of a grasp with moving targets match mj_step within 1e-3 rad / 1 mm."""
    qpos = _cached_grasp_qpos(sim, N)
    target = qpos[:, :16] + 0.08  # the fingers squeeze: joints move ~0.05 rad in 0.1 s
    sim.reset_worlds(torch.ones(N, dtype=torch.bool), qpos, target)
    for _ in range(2):
        sim.physics_step()
    w = 1  # a world holding variant 1
    mjm = scene.use_variant(int(sim.variant_ids[w]))
    d = mujoco.MjData(mjm)
    d.qpos[:] = qpos[w].double().numpy()
    d.ctrl[:] = target[w].double().numpy()
    for _ in range(12):
        mujoco.mj_step(mjm, d)
    ours = sim.data.qpos[w].double().numpy()
    assert np.abs(d.qpos[:16] - qpos[w, :16].numpy()).max() > 0.02  # the test sees real motion
    np.testing.assert_allclose(ours[:16], d.qpos[:16], atol=1e-3)
    np.testing.assert_allclose(ours[16:19], d.qpos[16:19], atol=1e-3)


def test_masked_reset_touches_only_masked_worlds(scene, sim):
    qpos = _cached_grasp_qpos(sim, N)
    sim.reset_worlds(torch.ones(N, dtype=torch.bool), qpos, qpos[:, :16])
    sim.physics_step()
    before = {k: getattr(sim.data, k).clone() for k in ("qpos", "qvel", "ctrl")}
    mask = torch.tensor([True, False, True, False, False, False])
    new = qpos.clone()
    new[:, 16:19] += 0.01
    sim.reset_worlds(mask, new, new[:, :16])
    for k, v in before.items():
        assert torch.equal(getattr(sim.data, k)[~mask], v[~mask]), k
    assert torch.equal(sim.data.qpos[mask], new[mask])
    assert (sim.data.qvel[mask] == 0).all()
    # poses follow the new qpos once kinematics ran (the env does so before rendering)
    sim.kinematics()
    mjm = scene.use_variant(int(sim.variant_ids[0]))
    d = mujoco.MjData(mjm)
    d.qpos[:] = new[0].double().numpy()
    mujoco.mj_kinematics(mjm, d)
    np.testing.assert_allclose(sim.data.geom_xpos[0].numpy(), d.geom_xpos, atol=1e-5)


def test_faults_are_detected(scene, sim):
    assert not sim.faults().any()
    sim.data.qvel[2, 3] = float("nan")
    sim.data.overflow[4] = 1  # NEFC overflow bit
    assert sim.faults().tolist() == [False, False, True, False, True, False]
    sim.data.overflow[4] = 1 << 12  # a solver iteration limit is not a fault
    sim.data.qvel[2, 3] = 0.0
    assert not sim.faults()[4]


def test_constants_match_mj_setconst(scene, sim):
    b = scene.object_body
    sim.model.body_mass[:, b] = torch.linspace(0.02, 0.2, N)
    sim.model.body_inertia[:, b] *= 2.0
    sim.refresh_object_constants()
    mjm = scene.mjm
    for w in (0, N - 1):
        scene.use_variant(int(sim.variant_ids[w]), mjm)
        mjm.body_mass[b] = float(sim.model.body_mass[w, b])
        mjm.body_inertia[b] = sim.model.body_inertia[w, b].double().numpy()
        mujoco.mj_setConst(mjm, mujoco.MjData(mjm))
        np.testing.assert_allclose(sim.model.body_invweight0[w, b].numpy(), mjm.body_invweight0[b], rtol=1e-4)
        dof = scene.object_dof
        np.testing.assert_allclose(sim.model.dof_invweight0[w, dof:dof + 6].numpy(), mjm.dof_invweight0[dof:dof + 6], rtol=1e-4)
        np.testing.assert_allclose(sim.model.body_subtreemass[w, [0, b]].numpy(), mjm.body_subtreemass[[0, b]], rtol=1e-5)


def test_randomization_ranges_and_mask(scene, sim):
    cfg = RandomizationConfig()
    dr = DomainRandomizer(sim, cfg, control_dt=0.05)
    b = scene.object_body
    nominal_mass = sim.model.body_mass[:, b].clone()
    mask = torch.tensor([True, True, False, True, False, True])
    dr.randomize(mask, torch.Generator().manual_seed(0))
    m = sim.model
    assert torch.equal(m.body_mass[~mask, b], nominal_mass[~mask])
    mass = m.body_mass[mask, b]
    assert ((mass >= 0.01) & (mass <= 0.25)).all()
    fr = m.geom_friction[mask, :, 0]
    assert ((fr >= 0.3) & (fr <= 3.0)).all() and (fr == fr[:, :1]).all()
    kp = m.actuator_gainprm[mask, :, 0]
    assert ((kp >= 2.9) & (kp <= 3.1)).all()
    assert torch.equal(m.actuator_biasprm[mask, :, 1], -kp)
    kd = -m.actuator_biasprm[mask, :, 2]
    assert ((kd >= 0.09) & (kd <= 0.11)).all()
    com = m.body_ipos[mask, b] - sim.nominal["body_ipos"][mask, b]
    assert (com.abs() <= 0.01 + 1e-7).all()
    assert torch.allclose(dr.priv[mask, 0], mass)
    with pytest.raises(ValueError, match="mass"):
        RandomizationConfig(mass=(0.3, 0.1))


def test_pushes_scale_with_mass_and_decay(scene, sim):
    dr = DomainRandomizer(sim, RandomizationConfig(push_prob=1.0), control_dt=0.05)
    dr.push(torch.Generator().manual_seed(0))
    f = sim.data.xfrc_applied[:, scene.object_body, :3]
    assert (f.abs() > 0).any() and torch.equal(f, dr.push_force)
    dr2 = DomainRandomizer(sim, RandomizationConfig(push_prob=0.0, push_decay=0.9), control_dt=0.08)
    assert dr2._decay == pytest.approx(0.9)


def test_views_cannot_be_rebound(sim):
    with pytest.raises(AttributeError, match="cannot rebind"):
        sim.data.qpos = torch.zeros(N, 23)
    with pytest.raises(ValueError, match="CUDA"):
        SimConfig(device="cpu", use_graph=True)
    with pytest.raises(ValueError, match="variant_ids"):
        BatchedSim(sim.scene, SimConfig(num_worlds=2), variant_ids=np.array([0, 99]))


def test_fingertip_contacts_from_the_contact_list(scene, sim):
    qpos = _cached_grasp_qpos(sim, N)
    sim.reset_worlds(torch.ones(N, dtype=torch.bool), qpos, qpos[:, :16])
    sim.physics_step()
    touching = sim.geom_contacts(torch.as_tensor(scene.fingertip_geoms), scene.object_geoms, max_dist=1e-3)
    assert touching.shape == (N, 4)
    assert (touching.sum(-1) >= 1).float().mean() >= 0.5  # cached grasps touch the object


def test_per_world_variant_frames_reach_the_physics():
    """Each world's object geom sits at its own variant's frame (here a 90° axis permutation
    of the hulls' inertial frames)."""
    scene = build_scene(SceneConfig(objects=("cylinder_tall", "cylinder_short"), round_primitives=False))
    sim = BatchedSim(scene, SimConfig(num_worlds=scene.num_variants))
    sim.kinematics()
    (g,) = scene.object_geoms
    for w in range(scene.num_variants):
        mjm = scene.use_variant(int(sim.variant_ids[w]))
        d = mujoco.MjData(mjm)
        d.qpos[:] = sim.data.qpos[w].double().numpy()
        mujoco.mj_kinematics(mjm, d)
        np.testing.assert_allclose(sim.data.geom_xmat[w, g].numpy().reshape(-1), d.geom_xmat[g], atol=1e-5)
    quats = scene.variant_rows["geom_quat"]
    assert not np.allclose(quats[0], quats[-1])  # the two shapes really have different frames


def test_cylinder_and_ball_worlds_hold_a_grasp_on_their_live_geom(scene, sim):
    """The module scene's cylinder and ball worlds hold a cached grasp for 10 control steps with
    fingertips on the object, and every object contact on the way is with the world's live
    geom (its variant's primitive at its scaled size): the parked geom never reaches the hand."""
    assert scene.object_kinds == ("cylinder", "sphere")
    ids = sim.variant_ids.numpy()
    live = scene.variant_geoms[ids]
    for w, v in enumerate(ids):
        var = scene.variants[v]
        size = scene.assets[var.object_name].scaled_primitive_size(var.scale)
        np.testing.assert_allclose(sim.model.geom_size[w, live[w]].numpy(), size, rtol=1e-6)
    qpos = _cached_grasp_qpos(sim, N)
    sim.reset_worlds(torch.ones(N, dtype=torch.bool), qpos, qpos[:, :16])
    seen = np.zeros(N, dtype=np.int64)
    for _ in range(10):
        sim.physics_step()
        k = int(sim.data.nacon[0])
        geom, world = sim.contacts.geom[:k].numpy(), sim.contacts.worldid[:k].numpy()
        on_object = np.isin(geom, scene.object_geoms)
        obj = np.where(on_object[:, 0], geom[:, 0], geom[:, 1])[on_object.any(axis=1)]
        assert (obj == live[world[on_object.any(axis=1)]]).all()
        seen += np.bincount(world[on_object.any(axis=1)], minlength=N)
    assert (seen > 0).all()
    pos, _ = sim.object_pose()
    assert (pos[:, 2] > 0.52).all() and (pos[:, 2] > qpos[:, scene.object_qpos + 2] - 0.04).all()
    assert not sim.faults().any()
    touching = sim.geom_contacts(torch.as_tensor(scene.fingertip_geoms), scene.object_geoms, max_dist=1e-3)
    assert touching.any(-1).all(), touching


@pytest.mark.parametrize("primitive", [True, False])
def test_box_box_contacts_match_classic_mujoco(primitive):
    """Finger links spread into each other touch with the depth classic MuJoCo finds, whether
    MuJoCo Warp collides box pairs analytically (the default) or with GJK/EPA."""
    import mujoco_warp as mjw

    scene = build_scene(SceneConfig(objects=("tennis_ball",), box_box_primitive=primitive))
    mjm = scene.mjm
    qpos = mjm.qpos0.copy()
    qpos[scene.object_qpos:scene.object_qpos + 3] = [0.0, 0.0, -1.0]  # the object out of reach
    qpos[[4, 8]] = [-0.15, 0.15]  # middle and ring abduct towards each other ...
    qpos[[5, 9]] = 0.8  # ... and flex: their distal boxes overlap by ~1 mm
    mjd = mujoco.MjData(mjm)
    mjd.qpos[:] = qpos
    mujoco.mj_forward(mjm, mjd)
    pair = {mjm.geom("middle_link3_box").id, mjm.geom("ring_link3_box").id}
    ref = min(c.dist for c in mjd.contact[:mjd.ncon] if {c.geom1, c.geom2} == pair)
    assert -3e-3 < ref < 0.0

    sim = BatchedSim(scene, SimConfig(num_worlds=1))
    assert bool(sim.m.opt.disableflags & mjw.DisableBit.NATIVECCD) == primitive
    geoms, _, dist = _contacts_at(sim, torch.as_tensor(qpos, dtype=torch.float32)[None])
    got = [d for g, d in zip(geoms, dist, strict=True) if set(g.tolist()) == pair]
    assert got, "no contact between the two distal links"
    assert abs(min(got) - ref) < 2e-4, (min(got), ref)


def _contacts_at(sim, qpos: torch.Tensor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contacts (geom pairs, world ids, distances) of every world put at ``qpos`` at rest."""
    import mujoco_warp as mjw
    import warp as wp

    sim.reset_worlds(torch.ones(qpos.shape[0], dtype=torch.bool), qpos, qpos[:, :16])
    with wp.ScopedDevice(sim.wp_device):
        mjw.forward(sim.m, sim.d)
    k = int(sim.data.nacon[0])
    c = sim.contacts
    return c.geom[:k].numpy(), c.worldid[:k].numpy(), c.dist[:k].numpy()


def _object_contacts_per_world(sim, qpos: torch.Tensor) -> np.ndarray:
    geom, world, _ = _contacts_at(sim, qpos)
    on_object = np.isin(geom, sim.scene.object_geoms).any(axis=1)
    return np.bincount(world[on_object], minlength=qpos.shape[0])


def test_every_variant_mesh_gets_multi_point_contacts():
    """MuJoCo builds a mesh's hull graph and face polygons only for meshes it must (collision
    or hull inertia); without them MuJoCo Warp finds no faces for multi-point contacts in
    the worlds whose variant is not the one compiled into the geom."""
    cfg = SceneConfig(objects=("cylinder_square", "apple"), round_primitives=False)
    scene = build_scene(cfg)
    m = scene.mjm
    for v in scene.variants:
        mid = m.mesh(v.mesh_name).id
        assert m.mesh_graphadr[mid] >= 0 and m.mesh_polynum[mid] > 0, v.mesh_name
    ids = np.repeat(np.arange(1, scene.num_variants), 2)  # every variant but the compiled one
    counts = {}
    for multi in (True, False):
        s = build_scene(SceneConfig(objects=cfg.objects, multiccd=multi, round_primitives=False))
        sim = BatchedSim(s, SimConfig(num_worlds=len(ids)), variant_ids=ids)
        counts[multi] = _object_contacts_per_world(sim, _cached_grasp_qpos(sim, 2))
    assert counts[True].sum() > 1.3 * counts[False].sum(), counts


def _object_pairs(geom: np.ndarray, world: np.ndarray, scene) -> Counter:
    """Contact points per (world, hand geom, object geom) among the contacts ``geom`` ``[K, 2]``."""
    out = Counter()
    for (a, b), w in zip(geom.tolist(), world.tolist(), strict=True):
        if b in scene.object_geoms:
            a, b = b, a
        if a in scene.object_geoms:
            out[w, b, a] += 1
    return out


@pytest.mark.parametrize("round_primitives", [True, False])
def test_object_contacts_match_classic_mujoco_in_every_variant(round_primitives):
    """Per world, MuJoCo Warp's object contacts are classic MuJoCo's on the same variant and
    grasp, whichever variant the world has: the same hand geoms touch the same (live) object
    geom, with as many points per pair up to one (multi-point contacts; the two place a
    cylinder's rim points a little differently) and, for hulls, per world up to one."""
    scene = build_scene(SceneConfig(objects=("cylinder_square", "apple", "tennis_ball"),
                                    round_primitives=round_primitives))
    ids = np.repeat(np.arange(scene.num_variants), 2)
    sim = BatchedSim(scene, SimConfig(num_worlds=len(ids)), variant_ids=ids)
    qpos = _cached_grasp_qpos(sim, 2)
    geom, world, _ = _contacts_at(sim, qpos)
    got, ref = _object_pairs(geom, world, scene), Counter()
    for w, v in enumerate(ids):
        mjm = scene.use_variant(int(v))
        mjd = mujoco.MjData(mjm)
        mjd.qpos[:] = qpos[w].double().numpy()
        mujoco.mj_forward(mjm, mjd)
        c = mjd.contact[:mjd.ncon]
        ref.update(_object_pairs(np.stack([c.geom1, c.geom2], axis=1), np.full(mjd.ncon, w), scene))
    assert set(got) == set(ref)
    assert all(abs(got[k] - ref[k]) <= 1 for k in ref), {k: (got[k], ref[k]) for k in ref if got[k] != ref[k]}
    assert {g for _, _, g in ref} == set(scene.variant_geoms[ids].tolist())  # only live geoms touch
    assert all(g == scene.variant_geoms[ids[w]] for w, _, g in ref)
    per_world = [np.bincount([w for (w, _, _), n in counts.items() for _ in range(n)], minlength=len(ids))
                 for counts in (got, ref)]
    if not round_primitives:
        assert np.abs(per_world[0] - per_world[1]).max() <= 1, per_world
    assert np.mean(per_world[1]) > 6  # grasps with multi-point contacts, not single points
