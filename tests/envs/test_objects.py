"""Procedural object meshes, hulls and the multi-variant scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from dexhier.envs.objects import (
    ALL_OBJECTS,
    HELDOUT_OBJECTS,
    MAX_HULL_VERTICES,
    SOFT_SOLREF,
    TRAIN_OBJECTS,
    make_object,
    validate_mesh,
)
from dexhier.envs.scene import PARK_OFFSET, VARIANT_FIELDS, SceneConfig, build_scene


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_objects_are_watertight_with_small_hulls(name):
    obj = make_object(name)
    assert obj.mesh.is_watertight and obj.mesh.volume > 0
    assert 4 <= len(obj.hull_vertices) <= MAX_HULL_VERTICES
    assert np.max(obj.mesh.extents) == pytest.approx(obj.nominal_size, rel=1e-6)
    hull = trimesh.convex.convex_hull(obj.hull_vertices)
    # the reduced hull still covers nearly all of the shape (volume within 15 %)
    assert hull.volume == pytest.approx(obj.mesh.convex_hull.volume, rel=0.15)


def test_sets_and_soft_objects():
    assert {"cylinder_short", "tennis_ball", "apple", "piggy_bank"} <= set(TRAIN_OBJECTS)
    assert {"soft_cube", "tiny_cube", "lemon", "ball_with_holes", "squishy_ball", "tennis_ball"} == set(HELDOUT_OBJECTS)
    assert make_object("squishy_ball").solref == SOFT_SOLREF
    assert make_object("tennis_ball").solref != SOFT_SOLREF


def test_bad_meshes_raise_clear_errors():
    box = trimesh.creation.box()
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    with pytest.raises(ValueError, match="not watertight"):
        validate_mesh(open_box, "open")
    faces = np.vstack([box.faces, [[0, 0, 1]]])
    with pytest.raises(ValueError, match="degenerate"):
        validate_mesh(trimesh.Trimesh(box.vertices, faces, process=False), "degenerate")
    with pytest.raises(KeyError, match="unknown object"):
        make_object("teapot")
    with pytest.raises(ValueError, match="scale"):
        make_object("apple").scaled(0.0)
    with pytest.raises(ValueError, match="no MuJoCo primitive"):
        make_object("apple").scaled_primitive_size(1.0)


@pytest.mark.parametrize("name", ["cylinder_short", "cylinder_square", "cylinder_tall", "tennis_ball", "squishy_ball"])
def test_round_objects_are_their_primitive(name):
    """The render mesh's vertices lie on the primitive's surface, and it spans the mesh's bounds."""
    obj = make_object(name)
    v = obj.mesh.vertices
    size = obj.scaled_primitive_size(1.1)
    if obj.primitive == "cylinder":
        r, h = obj.primitive_size[:2]
        rim = np.linalg.norm(v[:, :2], axis=1)
        assert np.allclose(rim[rim > 1e-9], r) and np.allclose(np.abs(v[:, 2]), h)
        np.testing.assert_allclose(obj.mesh.bounds[1], [r, r, h], rtol=1e-6)
    else:
        assert obj.primitive == "sphere"
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), obj.primitive_size[0])
    np.testing.assert_allclose(size, np.asarray(obj.primitive_size) * 1.1)
    assert {make_object(o).primitive for o in ("apple", "soft_cube", "lemon", "ball_with_holes")} == {None}


def test_scene_variants_and_rows():
    scene = build_scene(SceneConfig(objects=("tennis_ball", "tiny_cube"), round_primitives=False))
    assert [v.mesh_name for v in scene.variants] == ["tennis_ball_s0", "tennis_ball_s1", "tennis_ball_s2", "tiny_cube_s0"]
    for name, kind in VARIANT_FIELDS:  # geom rows per variant and object geom (one mesh geom here)
        lead = (scene.num_variants, 1) if kind == "geom" else (scene.num_variants,)
        assert scene.variant_rows[name].shape[:len(lead)] == lead, name
    # every variant points at its own mesh, and bigger scales give bigger bounds
    assert sorted(scene.variant_rows["geom_dataid"][:, 0].tolist()) == list(range(4))
    r = scene.variant_rows["geom_rbound"][:, 0]
    s = scene.variant_scales()
    assert np.all(np.diff(r[:3]) > 0) and np.all(np.diff(s[:3]) > 0)
    assert abs(s[3] - 1.0) <= 0.025


def test_round_objects_get_primitive_geoms_and_hulls_only_when_asked():
    """One object geom per collision kind among the loaded variants; each variant's live geom
    has its own scaled shape, the others are parked; round_primitives=False is one mesh geom."""
    mjGEOM = mujoco.mjtGeom
    objects = ("cylinder_tall", "apple", "tennis_ball")
    scene = build_scene(SceneConfig(objects=objects))
    m = scene.mjm
    assert scene.object_kinds == ("mesh", "cylinder", "sphere")
    assert m.geom_type[scene.object_geoms].tolist() == [mjGEOM.mjGEOM_MESH, mjGEOM.mjGEOM_CYLINDER, mjGEOM.mjGEOM_SPHERE]
    assert (m.geom_bodyid[scene.object_geoms] == scene.object_body).all()
    assert m.nmesh == 3  # only the apple's variants need a hull mesh
    rows, scales = scene.variant_rows, scene.variant_scales()
    for v, var in enumerate(scene.variants):
        col = scene.object_kinds.index(var.kind)
        assert scene.variant_geoms[v] == scene.object_geoms[col]
        assert var.kind == {"cylinder_tall": "cylinder", "apple": "mesh", "tennis_ball": "sphere"}[var.object_name]
        for j in range(len(scene.object_geoms)):
            assert np.allclose(rows["geom_pos"][v, j], PARK_OFFSET) == (j != col)
            assert rows["geom_rbound"][v, j] > 0  # a zero bound would read as a plane to the broad phase
        if var.kind != "mesh":
            size = scene.assets[var.object_name].scaled_primitive_size(scales[v])
            np.testing.assert_allclose(rows["geom_size"][v, col], size)
            np.testing.assert_allclose(rows["geom_quat"][v, col], [1, 0, 0, 0])
    # MuJoCo's own inertia of each shape: a solid cylinder and a solid sphere of the object's mass
    cyl = next(v for v, var in enumerate(scene.variants) if var.kind == "cylinder")
    r, h = rows["geom_size"][cyl, 1, :2]
    m0 = rows["body_mass"][cyl]
    np.testing.assert_allclose(rows["body_inertia"][cyl], [m0 * (3 * r**2 + 4 * h**2) / 12] * 2 + [m0 * r**2 / 2])
    # the classic model is on variant 0 (a cylinder): its other geoms are parked
    np.testing.assert_allclose(m.geom_pos[scene.object_geoms[[0, 2]]], [PARK_OFFSET] * 2)

    only_hulls = build_scene(SceneConfig(objects=("apple", "lemon")))
    assert only_hulls.object_kinds == ("mesh",) and len(only_hulls.object_geoms) == 1
    only_round = build_scene(SceneConfig(objects=("cylinder_short",)))
    assert only_round.object_kinds == ("cylinder",) and only_round.mjm.nmesh == 0
    hulls = build_scene(SceneConfig(objects=objects, round_primitives=False))
    assert hulls.object_kinds == ("mesh",) and hulls.mjm.nmesh == scene.num_variants
    assert hulls.mjm.geom_type[hulls.object_geom] == mjGEOM.mjGEOM_MESH
    assert {v.kind for v in hulls.variants} == {"mesh"}


def test_variant_scales_do_not_depend_on_the_other_objects():
    a = build_scene(SceneConfig(objects=("apple",)))
    b = build_scene(SceneConfig(objects=("lemon", "apple")))
    np.testing.assert_allclose(a.variant_scales(), b.variant_scales()[3:])


def test_scene_config_errors():
    with pytest.raises(ValueError, match="unknown"):
        SceneConfig(objects=("teapot",))
    with pytest.raises(ValueError, match="empty"):
        SceneConfig(objects=())
    with pytest.raises(ValueError, match="cone"):
        SceneConfig(cone="round")
    with pytest.raises(ValueError, match=r"hull_vertices must be in \[4, 64\]"):
        SceneConfig(hull_vertices=65)


def test_coarser_hulls_reach_the_model():
    """SceneConfig.hull_vertices bounds every variant's collision mesh in the compiled model,
    and even a 16-vertex hull keeps the bounding radius within 5 %."""
    objects = ("tennis_ball", "cylinder_tall")
    full, coarse = (build_scene(SceneConfig(objects=objects, hull_vertices=n, round_primitives=False)) for n in (64, 16))
    for scene, cap in ((full, 64), (coarse, 16)):
        m = scene.mjm
        counts = [m.mesh_vertnum[i] for i in range(m.nmesh)]
        assert max(counts) <= cap and (cap == 64 or max(counts) == cap), counts
    np.testing.assert_allclose(coarse.variant_rows["geom_rbound"], full.variant_rows["geom_rbound"], rtol=0.05)
