"""The hand + object scene: one MuJoCo model that holds every object variant.

MuJoCo Warp keeps one model topology for all worlds but reads ``geom_dataid`` and the geom
bounds, placement and body inertial fields per world. So the model has a single free object
body, and each world's (object, scale) *variant* is chosen by writing that variant's rows of
``VARIANT_FIELDS`` into the batched model fields. A variant collides as one of
``OBJECT_GEOM_KINDS``: its convex hull (one mesh asset per such variant), the convex parts of a
user object's decomposition (``ObjectSpec.collision="decompose"``: one mesh asset and one mesh
geom per part) or, with ``SceneConfig.round_primitives``, the cylinder or sphere it is. Geom
types are the same in every world (MuJoCo Warp specialises its narrow phase per pair type when
the model is put), so the object body carries a fixed set of geoms: one per kind among the
loaded variants, and as many mesh geoms as the most parts of any variant. In each world the
geoms of its variant are live and the others sit ``PARK_OFFSET`` away in the object's frame,
where the broad phase drops every pair with them (their bounds stay real, so no filter mistakes
them for planes). The rows are read off one compiled model per variant in which only the live
geoms carry its shapes, so MuJoCo itself computes each shape's bounds and frame and the body's
inertia and inertial frame: from the live hull or primitive (the only geom with mass) or, for a
decomposition, from the true mesh's inertia tensor (:func:`true_inertial`).

Example:
    >>> from dexhier.envs.scene import SceneConfig, build_scene
    >>> scene = build_scene(SceneConfig(objects=("tennis_ball", "cylinder_square")))
    >>> scene.num_variants, scene.mjm.nq
    (6, 23)
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import mujoco
import numpy as np
import trimesh

from dexhier.envs.allegro import HandConfig, add_allegro_hand, fingertip_site_names
from dexhier.envs.objects import (
    ALL_OBJECTS,
    MAX_HULL_VERTICES,
    PRIMITIVE_KINDS,
    TRAIN_OBJECTS,
    ObjectAsset,
    ObjectSpec,
    make_object,
)

OBJECT_BODY = "object"
OBJECT_MASS = 0.1  # kg; domain randomization redraws it per world
# The object's geoms, in this order, named object_<kind> (and object_mesh_<k> for the k-th
# part of a decomposition, k >= 1).
OBJECT_GEOM_KINDS = ("mesh", *PRIMITIVE_KINDS)
# Where a world's unused object geoms sit, in the object's frame (m): far out of the hand's
# reach, even from an object that has been falling for seconds (a dropped grasp in the 2 s hold
# check falls ~20 m).
PARK_OFFSET = (0.0, 0.0, 1000.0)
# Model fields that differ between variants: (field, index kind) with kind "geom" (rows for
# every object geom) or "body" (the object body).
VARIANT_FIELDS = (
    ("geom_dataid", "geom"), ("geom_size", "geom"), ("geom_aabb", "geom"), ("geom_rbound", "geom"),
    ("geom_pos", "geom"), ("geom_quat", "geom"), ("geom_solref", "geom"),
    ("body_mass", "body"), ("body_inertia", "body"), ("body_ipos", "body"), ("body_iquat", "body"),
)


@dataclass(frozen=True)
class SceneConfig:
    """What goes into the scene and how MuJoCo solves it.

    Args:
        objects: object names (``dexhier.envs.objects.ALL_OBJECTS``); every scale in each
            object's list becomes a variant.
        user_objects: the user's own objects (:class:`~dexhier.envs.objects.ObjectSpec`, or
            mappings of its fields, as hydra gives them), loaded after ``objects``.
        scale_jitter: each variant's scale is its listed scale plus U(-j, j), drawn once per
            scene from ``seed`` (mesh geoms cannot be rescaled per world at run time).
        seed: seed of the jitter draw.
        hand: the hand's physical parameters.
        timestep: physics step (s); 120 Hz by default.
        iterations / ls_iterations: constraint solver iterations.
        cone: "pyramidal" or "elliptic" friction cones.
        impratio: friction-to-normal impedance ratio (elliptic cones).
        ccd_iterations: iterations of the convex (GJK/EPA) collision search for the mesh
            object; None keeps MuJoCo's default.
        ccd_tolerance: convergence tolerance (m) of that search; None keeps MuJoCo's 1e-6.
        multiccd: several contact points per flat convex contact (MuJoCo's multi-CCD, on by
            default); off gives one point per geom pair, a cheaper narrow phase.
        hull_vertices: the most vertices of each object's convex collision hull (4..64), for the
            objects that collide as hulls. Fewer make MuJoCo Warp's hand-object GJK/EPA and
            face clipping cheaper and the collision shape coarser; the shipped grasps were
            made with 64.
        round_primitives: collide the cylinders and balls as MuJoCo cylinder and sphere geoms,
            their true shapes (``dexhier.envs.objects``; on by default); off, every object
            collides as its convex hull with a single mesh geom.
        box_box_primitive: MuJoCo Warp only: collide box pairs (finger links with each other
            and the palm) with its analytic box-box routine (on by default here) instead of
            GJK/EPA, MuJoCo Warp's own default: the same contacts, more cheaply. Set through
            ``mjDSBL_NATIVECCD`` on the Warp model only; classic MuJoCo, where that flag means
            something else, keeps its own default.
        group_candidates: run MuJoCo Warp's narrow phase on the broad-phase candidates
            stable-sorted by geom-pair type (``dexhier.envs.narrowphase``), so each warp of a
            GJK/EPA kernel works on one pair type. Same contacts; wraps a private MuJoCo Warp
            function (checked against the pinned version). ``None`` (default): on for CUDA, where
            no GPU lane then idles on a pair of another type, off on the CPU. See
            :meth:`groups_candidates`.
    """

    objects: tuple[str, ...] = TRAIN_OBJECTS
    user_objects: tuple[ObjectSpec, ...] = ()
    scale_jitter: float = 0.025
    seed: int = 0
    hand: HandConfig = field(default_factory=HandConfig)
    timestep: float = 1.0 / 120.0
    iterations: int = 20
    ls_iterations: int = 10
    cone: str = "pyramidal"
    impratio: float = 1.0
    ccd_iterations: int | None = None
    ccd_tolerance: float | None = None
    multiccd: bool = True
    hull_vertices: int = MAX_HULL_VERTICES
    round_primitives: bool = True
    box_box_primitive: bool = True
    group_candidates: bool | None = None

    def __post_init__(self) -> None:
        specs = tuple(o if isinstance(o, ObjectSpec) else ObjectSpec.from_mapping(dict(o)) for o in self.user_objects)
        object.__setattr__(self, "user_objects", specs)
        if not self.objects and not specs:
            raise ValueError("SceneConfig.objects is empty; name at least one object (or give user_objects)")
        unknown = [o for o in self.objects if o not in ALL_OBJECTS]
        if unknown:
            raise ValueError(f"SceneConfig.objects: unknown {unknown}; choose from {ALL_OBJECTS}"
                             " (a mesh of your own goes in user_objects)")
        if len(set(self.object_names)) != len(self.object_names):
            raise ValueError(f"SceneConfig.objects and user_objects have duplicate names: {self.object_names}")
        if not 0 <= self.scale_jitter < 0.5:
            raise ValueError(f"SceneConfig.scale_jitter must be in [0, 0.5), got {self.scale_jitter}")
        if self.timestep <= 0 or self.iterations < 1 or self.ls_iterations < 1:
            raise ValueError("SceneConfig: timestep must be > 0 and iteration counts >= 1")
        if self.ccd_iterations is not None and self.ccd_iterations < 1:
            raise ValueError(f"SceneConfig.ccd_iterations must be >= 1 or None, got {self.ccd_iterations}")
        if self.ccd_tolerance is not None and not 0 < self.ccd_tolerance < 1e-2:
            raise ValueError(f"SceneConfig.ccd_tolerance must be in (0, 0.01) m or None, got {self.ccd_tolerance}")
        if not 4 <= self.hull_vertices <= MAX_HULL_VERTICES:
            raise ValueError(f"SceneConfig.hull_vertices must be in [4, {MAX_HULL_VERTICES}] (a hull needs 4; "
                             f"the issue's budget is {MAX_HULL_VERTICES}), got {self.hull_vertices}")
        if self.cone not in ("pyramidal", "elliptic"):
            raise ValueError(f"SceneConfig.cone must be 'pyramidal' or 'elliptic', got {self.cone!r}")

    @property
    def object_names(self) -> tuple[str, ...]:
        """Every object's name: the built-ins, then the user's objects."""
        return (*self.objects, *(o.name for o in self.user_objects))

    def groups_candidates(self, device: str) -> bool:
        """Whether the narrow phase runs on type-sorted candidates on ``device``."""
        if self.group_candidates is None:
            return str(device).startswith("cuda")
        return self.group_candidates


@dataclass(frozen=True)
class Variant:
    """One (object, scale) pair and how it collides.

    Args:
        object_name / scale: the object and its scale factor.
        mesh_name: the variant's name (``<object>_s<k>``): its grasp-cache key and, when it
            collides as a mesh, its mesh asset's name.
        soft: whether contacts use the soft ``solref``.
        kind: its collision geoms' kind, one of ``OBJECT_GEOM_KINDS``.
        parts: how many geoms of that kind it collides with: the parts of a convex
            decomposition (mesh assets ``<mesh_name>_p<k>``), else 1.
        decomposed: it collides as a decomposition (its body inertia is the true mesh's).
    """

    object_name: str
    scale: float
    mesh_name: str
    soft: bool
    kind: str
    parts: int = 1
    decomposed: bool = False

    def part_mesh_name(self, k: int) -> str:
        """The mesh asset of its ``k``-th collision geom of kind mesh."""
        return f"{self.mesh_name}_p{k}" if self.decomposed else self.mesh_name


@dataclass
class Scene:
    """A compiled scene and the per-variant model rows.

    Attributes:
        mjm: the compiled MuJoCo model, set to variant 0 (``use_variant``).
        variants: the variants, in id order.
        assets: the object assets by name (render meshes, hulls, parts, primitives).
        variant_rows: field name -> that field's rows per variant: ``[num_variants,
            len(object_geoms), ...]`` for the object geoms (the live geoms' real rows, the
            others parked), ``[num_variants, ...]`` for the object body.
        object_geoms: geom ids of the object body, in ``geom_slots`` order.
        geom_slots: ``(kind, k)`` of each of ``object_geoms``: its kind and which part of a
            variant of that kind it holds (0 for a hull or primitive).
        object_kinds: the collision kinds among the variants, in ``OBJECT_GEOM_KINDS`` order;
            each kind's first geom (part 0) is ``object_geoms[geom_slots.index((kind, 0))]``.
        variant_live: ``[num_variants, len(object_geoms)]`` bool: the geoms each variant
            collides with (the others are parked).
        variant_geoms: ``[num_variants]`` each variant's first live geom (its only one unless
            it is decomposed).
        object_geom: the first of ``object_geoms`` (the only one when every variant is a
            hull); for what all object geoms share, such as the nominal friction. Whatever
            depends on the variant (contacts, ray hits) must take ``object_geoms``.
        object_body / object_qpos / object_dof: indices in ``mjm``.
        hand_geoms: geom ids of the hand.
        fingertip_sites / fingertip_geoms: ids of the fingertip sites and capsules (index,
            middle, ring, thumb).
    """

    config: SceneConfig
    mjm: mujoco.MjModel
    variants: tuple[Variant, ...]
    assets: dict[str, ObjectAsset]
    variant_rows: dict[str, np.ndarray]
    object_geoms: np.ndarray
    geom_slots: tuple[tuple[str, int], ...]
    object_kinds: tuple[str, ...]
    variant_live: np.ndarray
    variant_geoms: np.ndarray
    object_body: int
    object_geom: int
    object_qpos: int
    object_dof: int
    hand_geoms: np.ndarray
    fingertip_sites: np.ndarray
    fingertip_geoms: np.ndarray

    @property
    def num_variants(self) -> int:
        return len(self.variants)

    def variant_scales(self) -> np.ndarray:
        return np.array([v.scale for v in self.variants], dtype=np.float64)

    def use_variant(self, v: int, mjm: mujoco.MjModel | None = None) -> mujoco.MjModel:
        """Writes variant ``v`` into a classic model (``self.mjm`` by default) and returns it.

        For classic MuJoCo tools (``mj_step`` parity checks, ``mj_ray`` references): the rows
        of every object geom (the live ones placed, the others parked, as in MuJoCo Warp) and
        of the body. It also widens the object body's bounding volume to the farthest live
        geom of any variant, because ``mj_ray`` culls against it and it was sized for variant
        0 at compile time, and it clears the object's "same frame" shortcuts: the compiler set
        them for variant 0's frames, and classic MuJoCo would then ignore another variant's
        geom and inertial frames (MuJoCo Warp has no such shortcut and always uses the rows).
        """
        mjm = mjm or self.mjm
        if not 0 <= v < self.num_variants:
            raise IndexError(f"variant {v} out of range [0, {self.num_variants})")
        for name, kind in VARIANT_FIELDS:
            idx = self.object_geoms if kind == "geom" else self.object_body
            getattr(mjm, name)[idx] = self.variant_rows[name][v]
        mjm.geom_sameframe[self.object_geoms] = 0
        mjm.body_sameframe[self.object_body] = 0
        adr = mjm.body_bvhadr[self.object_body]
        rows = self.variant_rows
        reach = (np.linalg.norm(rows["geom_pos"], axis=-1) + np.linalg.norm(rows["body_ipos"], axis=-1)[:, None]
                 + rows["geom_rbound"])
        reach = float(reach[self.variant_live].max())
        mjm.bvh_aabb[adr:adr + mjm.body_bvhnum[self.object_body]] = [0.0, 0.0, 0.0, reach, reach, reach]
        return mjm


def object_geom_name(kind: str, part: int = 0) -> str:
    """The name of the object's geom of collision kind ``kind`` (``OBJECT_GEOM_KINDS``) that
    holds part ``part`` of a variant of that kind."""
    return f"{OBJECT_BODY}_{kind}" if part == 0 else f"{OBJECT_BODY}_{kind}_{part}"


def true_inertial(mesh: trimesh.Trimesh, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass ``[3]`` and MuJoCo ``fullinertia`` ``[6]`` (xx, yy, zz, xy, xz, yz, about
    the centre of mass, in the mesh's frame) of the closed ``mesh`` filled uniformly to ``mass``.

    Used for a decomposed object: its parts are the convex hulls of pieces of the surface, so
    they overlap where a piece is not convex and fill small concavities; summing them would
    count that volume twice or wrongly. The closed true mesh has the exact volume integrals.
    """
    tensor = np.asarray(mesh.moment_inertia, np.float64) * (mass / float(mesh.volume))  # density 1 -> mass
    full = np.array([tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]])
    return np.asarray(mesh.center_mass, np.float64), full


def _make_spec(cfg: SceneConfig, meshes: dict[str, tuple[np.ndarray, np.ndarray]],
               slots: tuple[tuple[str, int], ...]) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = cfg.timestep
    spec.option.iterations = cfg.iterations
    spec.option.ls_iterations = cfg.ls_iterations
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = (mujoco.mjtCone.mjCONE_ELLIPTIC if cfg.cone == "elliptic"
                        else mujoco.mjtCone.mjCONE_PYRAMIDAL)
    spec.option.impratio = cfg.impratio
    if cfg.ccd_iterations is not None:
        spec.option.ccd_iterations = cfg.ccd_iterations
    if cfg.ccd_tolerance is not None:
        spec.option.ccd_tolerance = cfg.ccd_tolerance
    if not cfg.multiccd:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_MULTICCD
    spec.option.gravity = [0.0, 0.0, -9.81]
    add_allegro_hand(spec, cfg.hand)
    for name, (verts, faces) in meshes.items():
        mesh = spec.add_mesh(name=name, uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
        # MuJoCo builds a mesh's hull graph and face polygons only when a geom collides with it
        # or its inertia comes from the hull. Every variant but the one compiled into the geom
        # would lack them, and MuJoCo Warp would then find no faces for multi-point contacts
        # and scan every vertex for support points. The meshes are hulls already, so the
        # convex inertia is their own.
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
    base = np.asarray(cfg.hand.base_pos)
    obj = spec.worldbody.add_body(name=OBJECT_BODY, pos=(base + [0.05, 0.0, 0.09]).tolist())
    obj.add_freejoint(name="object_free")
    for kind, part in slots:  # shapes and masses are set per variant (_set_variant)
        geom = obj.add_geom(name=object_geom_name(kind, part), type=_GEOM_TYPES[kind], condim=3,
                            rgba=[0.8, 0.3, 0.2, 1.0])
        if kind == "mesh":
            geom.meshname = next(iter(meshes))
    # A camera for MuJoCo's own renderers (the depth benchmark's baselines).
    spec.worldbody.add_camera(name="depth", pos=[0.14, 0.16, 0.81], mode=mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY,
                              targetbody=OBJECT_BODY, fovy=58.0)
    return spec


_GEOM_TYPES = {"mesh": mujoco.mjtGeom.mjGEOM_MESH, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
               "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}


def _is_live(v: Variant, slot: tuple[str, int]) -> bool:
    return slot[0] == v.kind and slot[1] < v.parts


def _set_variant(spec: mujoco.MjSpec, v: Variant, asset: ObjectAsset, slots: tuple[tuple[str, int], ...]) -> None:
    """Gives the variant's geoms their shapes and contact softness, and the live hull or
    primitive the object's mass; the other object geoms (and a decomposition's parts, whose
    body inertia :func:`_compile_variant` sets) get no mass, so the compiled body inertia is
    the live shape's alone."""
    for slot in slots:
        geom = spec.geom(object_geom_name(*slot))
        geom.mass = OBJECT_MASS if _is_live(v, slot) and not v.decomposed else 0.0
    for part in range(v.parts):
        live = spec.geom(object_geom_name(v.kind, part))
        live.solref = list(asset.solref)
        if v.kind == "mesh":
            live.meshname = v.part_mesh_name(part)
        else:
            live.size = list(asset.scaled_primitive_size(v.scale))


def _compile_variant(spec: mujoco.MjSpec, v: Variant, asset: ObjectAsset) -> mujoco.MjModel:
    """The model with variant ``v`` set (``_set_variant``). A decomposed variant's body gets
    the true mesh's mass distribution as an explicit inertial, on a copy of the spec (MuJoCo
    keeps an explicit inertial once set, and the other variants take theirs from the geoms);
    MuJoCo diagonalises it into the body's inertia and frame."""
    if not v.decomposed:
        return spec.compile()
    spec = spec.copy()
    body = spec.body(OBJECT_BODY)
    com, full = true_inertial(asset.scaled(v.scale)[0], OBJECT_MASS)
    body.explicitinertial = True
    body.mass, body.ipos, body.fullinertia = OBJECT_MASS, com.tolist(), full.tolist()
    return spec.compile()


def _variants(cfg: SceneConfig, assets: dict[str, ObjectAsset]) -> list[Variant]:
    out = []
    for name in cfg.object_names:
        # Seeded per object, so a variant's scale does not depend on which objects are loaded
        # with it (one grasp cache serves every subset).
        rng = np.random.default_rng([cfg.seed, zlib.crc32(name.encode())])
        asset = assets[name]
        kind = asset.primitive if cfg.round_primitives and asset.primitive is not None else "mesh"
        if asset.parts:
            kind = "mesh"
        for i, s in enumerate(asset.scales):
            jitter = rng.uniform(-cfg.scale_jitter, cfg.scale_jitter) if cfg.scale_jitter else 0.0
            out.append(Variant(name, float(s + jitter), f"{name}_s{i}", asset.soft, kind,
                               parts=max(len(asset.parts), 1), decomposed=bool(asset.parts)))
    return out


def _slots(variants: list[Variant]) -> tuple[tuple[str, int], ...]:
    """The object's geoms: per kind among the variants, as many as its variants' most parts."""
    return tuple((kind, part) for kind in OBJECT_GEOM_KINDS
                 for part in range(max((v.parts for v in variants if v.kind == kind), default=0)))


def build_scene(cfg: SceneConfig | None = None) -> Scene:
    """Builds the scene for ``cfg`` (one compile per variant to read its model rows)."""
    cfg = cfg or SceneConfig()
    assets = {name: make_object(name, max_hull_vertices=cfg.hull_vertices) for name in cfg.objects}
    assets.update({o.name: o.asset(max_hull_vertices=cfg.hull_vertices) for o in cfg.user_objects})
    variants = _variants(cfg, assets)
    slots = _slots(variants)
    kinds = tuple(dict.fromkeys(kind for kind, _ in slots))
    meshes = {}
    for v in variants:
        if v.kind == "mesh":
            asset = assets[v.object_name]
            hulls = asset.scaled_parts(v.scale) if v.decomposed else (asset.scaled(v.scale)[1],)
            for part, verts in enumerate(hulls):
                h = trimesh.convex.convex_hull(verts)
                meshes[v.part_mesh_name(part)] = (np.asarray(h.vertices), np.asarray(h.faces))
    spec = _make_spec(cfg, meshes, slots)
    firsts = {slot: next(k for k, v in enumerate(variants) if _is_live(v, slot)) for slot in slots}
    for first in dict.fromkeys(firsts.values()):  # every object geom gets a valid shape before the first compile
        _set_variant(spec, variants[first], assets[variants[first].object_name], slots)
    live: list[dict[str, np.ndarray]] = []  # per variant: field -> rows of every object geom [slots, ...] / the body
    mjm = None
    for k, v in enumerate(variants):
        _set_variant(spec, v, assets[v.object_name], slots)
        model = _compile_variant(spec, v, assets[v.object_name])
        if k == 0:
            mjm = model
        gids = [model.geom(object_geom_name(*slot)).id for slot in slots]
        bid = model.body(OBJECT_BODY).id
        live.append({name: np.array(getattr(model, name)[gids if kind == "geom" else bid])
                     for name, kind in VARIANT_FIELDS})
    assert mjm is not None
    # A parked geom keeps the real rows of the first variant that uses it, moved out of reach.
    parked = {slot: {name: live[first][name][j] for name, kind in VARIANT_FIELDS if kind == "geom"}
              for j, (slot, first) in enumerate(firsts.items())}
    for slot_rows in parked.values():
        slot_rows["geom_pos"] = np.asarray(PARK_OFFSET, dtype=np.float64)
    is_live = np.array([[_is_live(v, slot) for slot in slots] for v in variants], dtype=bool)
    rows = {}
    for name, field_kind in VARIANT_FIELDS:
        if field_kind == "body":
            rows[name] = np.stack([row[name] for row in live])
        else:  # a row per object geom: the variant's own for its live geoms, the parked one else
            rows[name] = np.stack([[row[name][j] if is_live[k, j] else parked[slot][name]
                                    for j, slot in enumerate(slots)]
                                   for k, row in enumerate(live)])
    obj_body = mjm.body(OBJECT_BODY).id
    object_geoms = np.array([mjm.geom(object_geom_name(*slot)).id for slot in slots], dtype=np.int64)
    hand_geoms = np.array([g for g in range(mjm.ngeom) if mjm.geom_bodyid[g] != obj_body], dtype=np.int64)
    scene = Scene(
        config=cfg,
        mjm=mjm,
        variants=tuple(variants),
        assets=assets,
        variant_rows=rows,
        object_geoms=object_geoms,
        geom_slots=slots,
        object_kinds=kinds,
        variant_live=is_live,
        variant_geoms=object_geoms[is_live.argmax(axis=1)],
        object_body=obj_body,
        object_geom=int(object_geoms[0]),
        object_qpos=int(mjm.jnt_qposadr[mjm.body_jntadr[obj_body]]),
        object_dof=int(mjm.jnt_dofadr[mjm.body_jntadr[obj_body]]),
        hand_geoms=hand_geoms,
        fingertip_sites=np.array([mjm.site(s).id for s in fingertip_site_names()], dtype=np.int64),
        fingertip_geoms=np.array([mjm.geom(s).id for s in fingertip_site_names()], dtype=np.int64),
    )
    scene.use_variant(0)  # the compiled model has every object geom at the origin: park the unused
    return scene
