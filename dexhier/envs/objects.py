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

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from dexhier.config import dataclass_from
from dexhier.envs.decomposition import DecompositionConfig, cached_decomposition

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
        parts: vertices (``[<=64, 3]`` each, metres) of the convex parts of a convex
            decomposition, when the object collides as those (``ObjectSpec.collision``);
            empty: it collides as its hull (or primitive).
    """

    name: str
    mesh: trimesh.Trimesh
    hull_vertices: np.ndarray
    nominal_size: float
    scales: tuple[float, ...]
    soft: bool = False
    primitive: str | None = None
    primitive_size: tuple[float, float, float] | None = None
    parts: tuple[np.ndarray, ...] = ()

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

    def scaled_parts(self, scale: float) -> tuple[np.ndarray, ...]:
        """The convex parts' vertices at ``scale`` × nominal size (empty without a decomposition)."""
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        return tuple(p * scale for p in self.parts)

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


MIN_USER_SIZE, MAX_USER_SIZE = 0.02, 0.12  # m: the largest extents the Allegro hand can hold
USER_SCALES = (0.9, 1.0, 1.1)
COLLISION_MODES = ("hull", "decompose")  # how a user object collides (ObjectSpec.collision)


@dataclass(frozen=True)
class ObjectSpec:
    """A user's own object: a mesh file (or mesh) made into an :class:`ObjectAsset`.

    It goes in ``SceneConfig.user_objects`` beside the built-in names; from the command line
    as a mapping, e.g. ``+env.scene.user_objects=[{name: mug, mesh: /data/mug.obj,
    nominal_size: 0.07}]``. It collides as its convex hull (at most ``MAX_HULL_VERTICES``
    vertices, as the built-ins) or, with ``collision="decompose"``, as the convex parts of a
    CoACD decomposition (``dexhier.envs.decomposition``; each part one mesh geom of the object
    body, at most ``MAX_HULL_VERTICES`` vertices each), so that a torus's hole or a mug's inside
    stays open. Either way it renders as its true surface. Without a grasp cache for it, the
    env generates one and stores it at ``grasp_cache`` (see :meth:`grasp_cache_path`).

    Args:
        name: its name, also the prefix of its variants' grasp-cache keys; must differ from
            the built-in names.
        mesh: path of an OBJ, STL, PLY or GLB file, or a ``trimesh.Trimesh``; any units (it is
            rescaled to ``nominal_size``) and placement (it is centred on its bounding box).
        nominal_size: its largest extent at scale 1, metres, in [``MIN_USER_SIZE``,
            ``MAX_USER_SIZE``].
        scales: the scale factors worlds draw from (each one a variant).
        soft: contacts use the soft ``solref``.
        grasp_cache: where its grasps are kept (an ``.npz`` path); None: beside the mesh file
            (``<mesh stem>.<name>.grasps.npz``); required for an in-memory mesh.
        grasps_per_variant: grasps generated per variant when there is no cache.
        grasp_worlds: parallel worlds of that generation.
        collision: ``"hull"`` (one convex hull, the default; right for convex or nearly convex
            shapes) or ``"decompose"`` (several convex parts; needs ``dexhier[decompose]``).
        decomposition: CoACD's settings for ``collision="decompose"`` (threshold, most parts,
            seed); from the command line a mapping, e.g. ``{max_parts: 8}``.
        decomposition_cache: where the parts are kept (an ``.npz`` path; decomposing takes
            seconds); None: beside the mesh file (``<mesh stem>.<name>.parts.npz``) or, for an
            in-memory mesh, beside ``grasp_cache``. See :meth:`decomposition_cache_path`.
    """

    name: str
    mesh: str | trimesh.Trimesh = field(compare=False)
    nominal_size: float = 0.07
    scales: tuple[float, ...] = USER_SCALES
    soft: bool = False
    grasp_cache: str | None = None
    grasps_per_variant: int = 100
    grasp_worlds: int = 256
    collision: str = "hull"
    decomposition: DecompositionConfig = field(default_factory=DecompositionConfig)
    decomposition_cache: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"ObjectSpec.name must be an identifier-like string (letters, digits, _), "
                             f"got {self.name!r}")
        if self.name in _RECIPES:
            raise ValueError(f"ObjectSpec.name {self.name!r} is a built-in object; choose another name")
        if not MIN_USER_SIZE <= self.nominal_size <= MAX_USER_SIZE:
            raise ValueError(
                f"object {self.name!r}: nominal_size {self.nominal_size} m is outside the hand's range "
                f"[{MIN_USER_SIZE}, {MAX_USER_SIZE}] m (2-12 cm largest extent); give the size in metres")
        scales = tuple(float(s) for s in self.scales)
        if not scales or any(not 0.5 <= s <= 2.0 for s in scales):
            raise ValueError(f"object {self.name!r}: scales must be a non-empty list in [0.5, 2], got {self.scales}")
        if max(scales) * self.nominal_size > MAX_USER_SIZE or min(scales) * self.nominal_size < MIN_USER_SIZE:
            raise ValueError(f"object {self.name!r}: scales {scales} take nominal_size {self.nominal_size} m out of "
                             f"[{MIN_USER_SIZE}, {MAX_USER_SIZE}] m")
        object.__setattr__(self, "scales", scales)
        if not isinstance(self.mesh, str | trimesh.Trimesh):
            raise TypeError(f"object {self.name!r}: mesh must be a file path or a trimesh.Trimesh, "
                            f"got {type(self.mesh).__name__}")
        if isinstance(self.mesh, trimesh.Trimesh) and self.grasp_cache is None:
            raise ValueError(f"object {self.name!r}: an in-memory mesh has no folder to keep its grasps in; "
                             "pass grasp_cache='/path/name.grasps.npz'")
        if self.grasps_per_variant < 1 or self.grasp_worlds < 1:
            raise ValueError(f"object {self.name!r}: grasps_per_variant and grasp_worlds must be >= 1")
        if self.collision not in COLLISION_MODES:
            raise ValueError(f"object {self.name!r}: collision must be one of {COLLISION_MODES}, "
                             f"got {self.collision!r}")
        if not isinstance(self.decomposition, DecompositionConfig):
            raise TypeError(f"object {self.name!r}: decomposition must be a DecompositionConfig (or, from a "
                            f"mapping, its fields), got {type(self.decomposition).__name__}")

    @classmethod
    def from_mapping(cls, options: dict) -> ObjectSpec:
        """From a plain mapping (a hydra list entry); raises on keys it lacks."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ValueError(f"ObjectSpec has no option(s) {unknown}; valid options: {sorted(names)}")
        if "name" not in options or "mesh" not in options:
            raise ValueError(f"a user object needs at least name and mesh, got {sorted(options)}")
        return dataclass_from(cls, options)

    def grasp_cache_path(self) -> Path:
        """Where this object's grasps are kept (``grasp_cache`` or beside the mesh file)."""
        if self.grasp_cache is not None:
            return Path(self.grasp_cache)
        mesh = Path(self.mesh)
        return mesh.with_name(f"{mesh.stem}.{self.name}.grasps.npz")

    def decomposition_cache_path(self) -> Path:
        """Where this object's convex parts are kept (``decomposition_cache``, beside the mesh
        file, or beside ``grasp_cache`` for an in-memory mesh)."""
        if self.decomposition_cache is not None:
            return Path(self.decomposition_cache)
        if isinstance(self.mesh, trimesh.Trimesh):
            grasps = Path(self.grasp_cache)
            return grasps.with_name(f"{grasps.name.removesuffix('.npz').removesuffix('.grasps')}.parts.npz")
        mesh = Path(self.mesh)
        return mesh.with_name(f"{mesh.stem}.{self.name}.parts.npz")

    def load_mesh(self) -> trimesh.Trimesh:
        """The mesh as given (a copy), read from its file if a path."""
        if isinstance(self.mesh, trimesh.Trimesh):
            return self.mesh.copy()
        path = Path(self.mesh)
        if not path.is_file():
            raise FileNotFoundError(f"object {self.name!r}: mesh file {path} does not exist")
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as exc:  # trimesh raises many kinds for a bad file
            raise ValueError(f"object {self.name!r}: cannot read mesh file {path} ({type(exc).__name__}: {exc}); "
                             "give an OBJ, STL, PLY or GLB triangle mesh") from exc
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ValueError(f"object {self.name!r}: {path} holds no triangles; give an OBJ, STL, PLY or GLB "
                             "triangle mesh")
        return mesh

    def asset(self, *, max_hull_vertices: int = MAX_HULL_VERTICES) -> ObjectAsset:
        """The object at its nominal size, checked: a clean closed surface with volume; with
        ``collision="decompose"`` also its convex parts (read from
        :meth:`decomposition_cache_path`, or decomposed and stored there), each reduced to at
        most ``max_hull_vertices`` vertices as a hull is.

        Raises:
            ImportError: a decomposition is needed and CoACD is not installed.
            ValueError: a bad mesh, or too many or degenerate parts.
        """
        mesh = self.load_mesh()
        if not np.isfinite(mesh.vertices).all():
            raise ValueError(f"object {self.name!r}: the mesh has non-finite vertices")
        extent = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
        if not extent > 0.0:
            raise ValueError(f"object {self.name!r}: the mesh has no extent (all vertices coincide)")
        mesh.apply_scale(self.nominal_size / extent)
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        validate_mesh(mesh, self.name)
        smallest = float(np.min(mesh.extents))
        if smallest < 1e-3 * self.nominal_size or abs(float(mesh.volume)) < 1e-6 * self.nominal_size**3:
            raise ValueError(f"object {self.name!r}: the mesh is degenerate (extents {np.round(mesh.extents, 5)} m, "
                             f"volume {abs(float(mesh.volume)):.3g} m^3 at nominal size): flat or line-like, it has "
                             "no volume to grasp")
        if mesh.volume < 0:
            mesh.invert()  # inward-facing winding: the renderer needs outward normals
        parts = ()
        if self.collision == "decompose":
            found = cached_decomposition(mesh, self.decomposition, self.decomposition_cache_path(), name=self.name)
            parts = tuple(convex_hull_vertices(trimesh.convex.convex_hull(p), max_hull_vertices) for p in found)
        return ObjectAsset(name=self.name, mesh=mesh, hull_vertices=convex_hull_vertices(mesh, max_hull_vertices),
                           nominal_size=self.nominal_size, scales=self.scales, soft=self.soft, parts=parts)
