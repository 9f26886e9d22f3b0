"""Procedural object meshes, hulls and the multi-variant scene."""

from __future__ import annotations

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
from dexhier.envs.scene import VARIANT_FIELDS, SceneConfig, build_scene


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


def test_scene_variants_and_rows():
    scene = build_scene(SceneConfig(objects=("tennis_ball", "tiny_cube")))
    assert [v.mesh_name for v in scene.variants] == ["tennis_ball_s0", "tennis_ball_s1", "tennis_ball_s2", "tiny_cube_s0"]
    for name, _ in VARIANT_FIELDS:
        assert scene.variant_rows[name].shape[0] == scene.num_variants
    # every variant points at its own mesh, and bigger scales give bigger bounds
    assert sorted(scene.variant_rows["geom_dataid"].tolist()) == list(range(4))
    r = scene.variant_rows["geom_rbound"]
    s = scene.variant_scales()
    assert np.all(np.diff(r[:3]) > 0) and np.all(np.diff(s[:3]) > 0)
    assert abs(s[3] - 1.0) <= 0.025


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
    full, coarse = (build_scene(SceneConfig(objects=objects, hull_vertices=n)) for n in (64, 16))
    for scene, cap in ((full, 64), (coarse, 16)):
        m = scene.mjm
        counts = [m.mesh_vertnum[i] for i in range(m.nmesh)]
        assert max(counts) <= cap and (cap == 64 or max(counts) == cap), counts
    np.testing.assert_allclose(coarse.variant_rows["geom_rbound"], full.variant_rows["geom_rbound"], rtol=0.05)
