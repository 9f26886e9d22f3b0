"""Procedurally generated object meshes (trimesh, no downloads).

Every object is a watertight triangle mesh in metres, centred near its origin, with a convex
collision hull of at most ``MAX_HULL_VERTICES`` vertices (MuJoCo Warp's convex narrow phase
slows with hull size). Round shapes are star-shaped radial fields over an icosphere, which are
watertight by construction; the hull stands in for the few concave details (the apple's dimple,
the piggy bank's legs, the holes of the ball), which is what the collision shape of a single
convex geom can give.

The cylinders and the two plain balls are also exactly a MuJoCo primitive
(``ObjectAsset.primitive``), and the scene collides them as cylinder and sphere geoms
(``SceneConfig.round_primitives``): a 64-vertex hull lies up to ~2.3 mm inside a ball's surface
and ~0.2 mm inside a cylinder's (its 28-sided prism), where the primitive is the true shape,
and MuJoCo Warp collides a primitive with cheaper routines than GJK/EPA on a hull (analytic for
a sphere). Their meshes stay the render shape.

Training set: cylinders of several aspect ratios, tennis ball, apple, piggy bank. Held-out set
(the paper's real-world objects as rigid or soft stand-ins): soft cube, tiny cube, lemon, ball
with holes, squishy ball, tennis ball.

Example:
    >>> from dexhier.envs.objects import make_object
    >>> ball = make_object("tennis_ball")
    >>> ball.mesh.is_watertight, len(ball.hull_vertices) <= 64
    (True, True)
    >>> ball.primitive, round(ball.primitive_size[0], 6)  # MuJoCo sphere radius (m)
    ('sphere', 0.033)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import trimesh

MAX_HULL_VERTICES = 64
PRIMITIVE_KINDS = ("cylinder", "sphere")  # MuJoCo primitives an object can be exactly
DEFAULT_SOLREF = (0.02, 1.0)
SOFT_SOLREF = (0.06, 1.0)  # a longer contact time constant reads as a squishy surface


@dataclass(frozen=True)
class ObjectAsset:
    """One object shape at its nominal size.

    Args:
        name: registry name.
        mesh: watertight visual/render mesh, metres, nominal size.
        hull_vertices: ``[<=64, 3]`` vertices of the convex collision hull, metres.
        nominal_size: the shape's largest extent at scale 1 (m).
        scales: the scale factors worlds draw from (HORA's list of sizes).
        soft: whether contacts use the soft ``solref``.
        primitive: the MuJoCo primitive the shape is exactly (one of ``PRIMITIVE_KINDS``: a
            cylinder about the mesh's z axis or a sphere, both centred at its origin), or None.
        primitive_size: that primitive's MuJoCo ``geom_size`` at scale 1 (cylinder: radius,
            half-height; sphere: radius), the circle or sphere the mesh's vertices lie on.
    """

    name: str
    mesh: trimesh.Trimesh
    hull_vertices: np.ndarray
    nominal_size: float
    scales: tuple[float, ...]
    soft: bool = False
    primitive: str | None = None
    primitive_size: tuple[float, float, float] | None = None

    @property
    def solref(self) -> tuple[float, float]:
        return SOFT_SOLREF if self.soft else DEFAULT_SOLREF

    def scaled(self, scale: float) -> tuple[trimesh.Trimesh, np.ndarray]:
        """The mesh and hull vertices at ``scale`` × nominal size."""
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        mesh = self.mesh.copy()
        mesh.apply_scale(scale)
        return mesh, self.hull_vertices * scale

    def scaled_primitive_size(self, scale: float) -> tuple[float, float, float]:
        """The primitive's MuJoCo ``geom_size`` at ``scale`` × nominal size."""
        if self.primitive is None:
            raise ValueError(f"object {self.name!r} is no MuJoCo primitive; it collides as its hull")
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        return tuple(float(r * scale) for r in self.primitive_size)


def validate_mesh(mesh: trimesh.Trimesh, name: str) -> None:
    """Raises ``ValueError`` when ``mesh`` is not a clean closed surface."""
    if len(mesh.faces) == 0:
        raise ValueError(f"object {name!r}: the mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise ValueError(f"object {name!r}: the mesh has non-finite vertices")
    areas = mesh.area_faces
    tiny = areas < 1e-12 * max(float(areas.max()), 1e-30) + 1e-16
    if tiny.any():
        raise ValueError(
            f"object {name!r}: {int(tiny.sum())} degenerate (zero-area) faces; "
            "remove them (trimesh: mesh.update_faces(mesh.nondegenerate_faces())) and merge vertices"
        )
    if not mesh.is_watertight:
        raise ValueError(
            f"object {name!r}: the mesh is not watertight; close its holes (trimesh.repair.fill_holes) "
            "or generate it as a closed surface"
        )


def convex_hull_vertices(mesh: trimesh.Trimesh, max_vertices: int = MAX_HULL_VERTICES) -> np.ndarray:
    """Vertices of a convex hull of ``mesh`` with at most ``max_vertices`` vertices.

    Larger hulls are reduced by farthest-point sampling of the hull vertices (it keeps the
    extremes, so the reduced hull under-covers the true one by a fraction of a millimetre at
    these sizes) and re-hulling.
    """
    verts = np.asarray(mesh.convex_hull.vertices, dtype=np.float64)
    if len(verts) <= max_vertices:
        return verts
    chosen = [int(np.argmax(np.linalg.norm(verts, axis=1)))]
    dist = np.linalg.norm(verts - verts[chosen[0]], axis=1)
    for _ in range(max_vertices - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(verts - verts[nxt], axis=1))
    return np.asarray(trimesh.convex.convex_hull(verts[chosen]).vertices, dtype=np.float64)


def _radial(radius_fn: Callable[[np.ndarray], np.ndarray], subdivisions: int = 3) -> trimesh.Trimesh:
    """A star-shaped closed mesh: unit icosphere directions scaled by ``radius_fn(dirs)``."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    dirs = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    verts = dirs * radius_fn(dirs)[:, None]
    return trimesh.Trimesh(verts, sphere.faces, process=True)


def _bump(dirs: np.ndarray, centre, width: float) -> np.ndarray:
    centre = np.asarray(centre, dtype=np.float64)
    centre = centre / np.linalg.norm(centre)
    return np.exp(-(1.0 - dirs @ centre) / width)


def _cylinder(aspect: float) -> trimesh.Trimesh:
    # aspect = height / diameter; diameter 1 before scaling to the nominal size
    return trimesh.creation.cylinder(radius=0.5, height=aspect, sections=28)


def _sphere() -> trimesh.Trimesh:
    return _radial(lambda d: np.full(len(d), 0.5))


def _apple() -> trimesh.Trimesh:
    def r(d):
        z = d[:, 2]
        base = 0.5 * (1.0 + 0.06 * z - 0.05 * z**2)
        dimples = 0.12 * _bump(d, (0, 0, 1), 0.02) + 0.08 * _bump(d, (0, 0, -1), 0.03)
        return base * (1.0 - dimples)

    return _radial(r)


def _lemon() -> trimesh.Trimesh:
    def r(d):
        ellipsoid = 1.0 / np.sqrt((d[:, 0] / 0.5) ** 2 + (d[:, 1] / 0.36) ** 2 + (d[:, 2] / 0.36) ** 2)
        tips = 0.12 * (_bump(d, (1, 0, 0), 0.01) + _bump(d, (-1, 0, 0), 0.01))
        return ellipsoid * (1.0 + tips)

    return _radial(r)


def _piggy_bank() -> trimesh.Trimesh:
    def r(d):
        body = 1.0 / np.sqrt((d[:, 0] / 0.5) ** 2 + (d[:, 1] / 0.34) ** 2 + (d[:, 2] / 0.32) ** 2)
        snout = 0.22 * _bump(d, (1, 0, 0.05), 0.008)
        ears = 0.25 * (_bump(d, (0.6, 0.35, 0.7), 0.006) + _bump(d, (0.6, -0.35, 0.7), 0.006))
        legs = sum(0.3 * _bump(d, (sx * 0.55, sy * 0.45, -0.7), 0.006) for sx in (-1, 1) for sy in (-1, 1))
        return body * (1.0 + snout + ears + legs)

    return _radial(r)


def _ball_with_holes() -> trimesh.Trimesh:
    holes = trimesh.creation.icosahedron().vertices  # 12 evenly spread hole centres

    def r(d):
        dents = sum(_bump(d, h, 0.004) for h in holes)
        return 0.5 * (1.0 - 0.25 * np.clip(dents, 0.0, 1.0))

    return _radial(r, subdivisions=4)


def _cube() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(1.0, 1.0, 1.0))


def _primitive_size(kind: str, mesh: trimesh.Trimesh) -> tuple[float, float, float]:
    """MuJoCo ``geom_size`` of the ``kind`` primitive whose surface the mesh's vertices lie on."""
    v = np.asarray(mesh.vertices)
    if kind == "cylinder":
        return float(np.linalg.norm(v[:, :2], axis=1).max()), float(np.abs(v[:, 2]).max()), 0.0
    if kind == "sphere":
        return float(np.linalg.norm(v, axis=1).max()), 0.0, 0.0
    raise ValueError(f"unknown primitive {kind!r}; choose one of {PRIMITIVE_KINDS}")


@dataclass(frozen=True)
class _Recipe:
    build: Callable[[], trimesh.Trimesh]
    nominal_size: float
    scales: tuple[float, ...] = (0.9, 1.0, 1.1)
    soft: bool = False
    primitive: str | None = None
    kwargs: dict = field(default_factory=dict)


# Nominal sizes (largest extent, m) follow HORA's objects: 5-8 cm, graspable by the Allegro.
_RECIPES: dict[str, _Recipe] = {
    "cylinder_short": _Recipe(lambda: _cylinder(0.6), 0.075, primitive="cylinder"),
    "cylinder_square": _Recipe(lambda: _cylinder(1.0), 0.07, primitive="cylinder"),
    "cylinder_tall": _Recipe(lambda: _cylinder(1.4), 0.08, primitive="cylinder"),
    "tennis_ball": _Recipe(_sphere, 0.066, primitive="sphere"),
    "apple": _Recipe(_apple, 0.075),
    "piggy_bank": _Recipe(_piggy_bank, 0.085),
    "soft_cube": _Recipe(_cube, 0.06, soft=True),
    "tiny_cube": _Recipe(_cube, 0.035, scales=(1.0,)),
    "lemon": _Recipe(_lemon, 0.075),
    "ball_with_holes": _Recipe(_ball_with_holes, 0.07),
    "squishy_ball": _Recipe(_sphere, 0.065, soft=True, primitive="sphere"),
}
TRAIN_OBJECTS = ("cylinder_short", "cylinder_square", "cylinder_tall", "tennis_ball", "apple", "piggy_bank")
HELDOUT_OBJECTS = ("soft_cube", "tiny_cube", "lemon", "ball_with_holes", "squishy_ball", "tennis_ball")
ALL_OBJECTS = tuple(_RECIPES)


def make_object(name: str, *, max_hull_vertices: int = MAX_HULL_VERTICES) -> ObjectAsset:
    """Builds the named object at its nominal size (see ``ALL_OBJECTS``), its collision hull
    reduced to at most ``max_hull_vertices`` vertices."""
    if name not in _RECIPES:
        raise KeyError(f"unknown object {name!r}; choose one of {', '.join(ALL_OBJECTS)}")
    recipe = _RECIPES[name]
    mesh = recipe.build()
    extent = float(np.max(mesh.extents))
    mesh.apply_scale(recipe.nominal_size / extent)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    validate_mesh(mesh, name)
    return ObjectAsset(
        name=name,
        mesh=mesh,
        hull_vertices=convex_hull_vertices(mesh, max_hull_vertices),
        nominal_size=recipe.nominal_size,
        scales=recipe.scales,
        soft=recipe.soft,
        primitive=recipe.primitive,
        primitive_size=None if recipe.primitive is None else _primitive_size(recipe.primitive, mesh),
    )
