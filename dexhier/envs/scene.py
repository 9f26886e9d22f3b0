"""The hand + object scene: one MuJoCo model that holds every object variant.

MuJoCo Warp keeps one model topology for all worlds but reads ``geom_dataid`` and the geom
bounds, placement and body inertial fields per world. So the model has a single free object
body with a single mesh geom, and one mesh asset per (object, scale) *variant*; each world's
variant is chosen by writing that variant's row of ``VARIANT_FIELDS`` into the batched model
fields. The rows are read off one compiled model per variant, so MuJoCo itself computes each
mesh's inertia, bounds and frame (no re-derivation here).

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
    TRAIN_OBJECTS,
    ObjectAsset,
    make_object,
)

OBJECT_BODY = "object"
OBJECT_GEOM = "object"
# Model fields that differ between variants: (field, index kind) with kind "geom" or "body".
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
        hull_vertices: the most vertices of each object's convex collision hull (4..64). Fewer
            make MuJoCo Warp's hand-object GJK/EPA and face clipping cheaper and the
            collision shape coarser; the shipped grasps were made with 64.
        box_box_primitive: MuJoCo Warp only: collide box pairs (finger links with each other
            and the palm) with its analytic box-box routine (on by default here) instead of
            GJK/EPA, MuJoCo Warp's own default. Same contacts, ~9 % more env steps/s at
            16,384 worlds (``benchmarks/results/physics_variants-*``). Set through
            ``mjDSBL_NATIVECCD`` on the Warp model only; classic MuJoCo, where that flag means
            something else, keeps its own default.
        group_candidates: run MuJoCo Warp's narrow phase on the broad-phase candidates
            stable-sorted by geom-pair type (``dexhier.envs.narrowphase``), so each warp of a
            GJK/EPA kernel works on one pair type. Same contacts; wraps a private MuJoCo Warp
            function (checked against the pinned version). ``None`` (default): on for CUDA,
            where it gave +40 % env steps/s and +27 % planner train frames/s at the same grasp
            hold (H200, 16,384 worlds: 322.7k against 229.8k; 203.1k against 160.0k), off on
            the CPU (unmeasured there). See :meth:`groups_candidates`.
    """

    objects: tuple[str, ...] = TRAIN_OBJECTS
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
    box_box_primitive: bool = True
    group_candidates: bool | None = None

    def __post_init__(self) -> None:
        if not self.objects:
            raise ValueError("SceneConfig.objects is empty; name at least one object")
        unknown = [o for o in self.objects if o not in ALL_OBJECTS]
        if unknown:
            raise ValueError(f"SceneConfig.objects: unknown {unknown}; choose from {ALL_OBJECTS}")
        if len(set(self.objects)) != len(self.objects):
            raise ValueError(f"SceneConfig.objects has duplicates: {self.objects}")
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

    def groups_candidates(self, device: str) -> bool:
        """Whether the narrow phase runs on type-sorted candidates on ``device``."""
        if self.group_candidates is None:
            return str(device).startswith("cuda")
        return self.group_candidates


@dataclass(frozen=True)
class Variant:
    """One (object, scale) pair and the mesh asset that realises it."""

    object_name: str
    scale: float
    mesh_name: str
    soft: bool


@dataclass
class Scene:
    """A compiled scene and the per-variant model rows.

    Attributes:
        mjm: the compiled MuJoCo model (variant 0 in the object geom).
        variants: the variants, in id order.
        assets: the object assets by name (render meshes, hulls).
        variant_rows: field name -> ``[num_variants, ...]`` array of that field's rows for the
            object geom / body.
        object_body / object_geom / object_qpos / object_dof: indices in ``mjm``.
        hand_geoms: geom ids of the hand.
        fingertip_sites / fingertip_geoms: ids of the fingertip sites and capsules (index,
            middle, ring, thumb).
    """

    config: SceneConfig
    mjm: mujoco.MjModel
    variants: tuple[Variant, ...]
    assets: dict[str, ObjectAsset]
    variant_rows: dict[str, np.ndarray]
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

        For classic MuJoCo tools (``mj_step`` parity checks, ``mj_ray`` references): besides the
        variant rows it widens the object body's bounding volume to the largest variant,
        because ``mj_ray`` culls against it and it was sized for variant 0 at compile time,
        and it clears the object's "same frame" shortcuts: the compiler set them for variant
        0's mesh frame, and classic MuJoCo would then ignore another variant's geom and
        inertial frames (MuJoCo Warp has no such shortcut and always uses the rows).
        """
        mjm = mjm or self.mjm
        if not 0 <= v < self.num_variants:
            raise IndexError(f"variant {v} out of range [0, {self.num_variants})")
        for name, kind in VARIANT_FIELDS:
            idx = self.object_geom if kind == "geom" else self.object_body
            getattr(mjm, name)[idx] = self.variant_rows[name][v]
        mjm.geom_sameframe[self.object_geom] = 0
        mjm.body_sameframe[self.object_body] = 0
        adr = mjm.body_bvhadr[self.object_body]
        rows = self.variant_rows
        reach = float((np.linalg.norm(rows["geom_pos"], axis=1) + np.linalg.norm(rows["body_ipos"], axis=1)
                       + rows["geom_rbound"].reshape(-1)).max())
        mjm.bvh_aabb[adr:adr + mjm.body_bvhnum[self.object_body]] = [0.0, 0.0, 0.0, reach, reach, reach]
        return mjm


def _make_spec(cfg: SceneConfig, meshes: dict[str, tuple[np.ndarray, np.ndarray]]) -> mujoco.MjSpec:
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
    obj.add_geom(name=OBJECT_GEOM, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=next(iter(meshes)),
                 mass=0.1, condim=3, rgba=[0.8, 0.3, 0.2, 1.0])
    # A camera for MuJoCo's own renderers (the depth benchmark's baselines).
    spec.worldbody.add_camera(name="depth", pos=[0.14, 0.16, 0.81], mode=mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY,
                              targetbody=OBJECT_BODY, fovy=58.0)
    return spec


def _variants(cfg: SceneConfig, assets: dict[str, ObjectAsset]) -> list[Variant]:
    out = []
    for name in cfg.objects:
        # Seeded per object, so a variant's scale does not depend on which objects are loaded
        # with it (one grasp cache serves every subset).
        rng = np.random.default_rng([cfg.seed, zlib.crc32(name.encode())])
        for i, s in enumerate(assets[name].scales):
            jitter = rng.uniform(-cfg.scale_jitter, cfg.scale_jitter) if cfg.scale_jitter else 0.0
            out.append(Variant(name, float(s + jitter), f"{name}_s{i}", assets[name].soft))
    return out


def build_scene(cfg: SceneConfig | None = None) -> Scene:
    """Builds the scene for ``cfg`` (one compile per variant to read its model rows)."""
    cfg = cfg or SceneConfig()
    assets = {name: make_object(name, max_hull_vertices=cfg.hull_vertices) for name in cfg.objects}
    variants = _variants(cfg, assets)
    meshes = {}
    for v in variants:
        _, hull = assets[v.object_name].scaled(v.scale)
        h = trimesh.convex.convex_hull(hull)
        meshes[v.mesh_name] = (np.asarray(h.vertices), np.asarray(h.faces))
    spec = _make_spec(cfg, meshes)
    rows: dict[str, list[np.ndarray]] = {name: [] for name, _ in VARIANT_FIELDS}
    mjm = None
    for k, v in enumerate(variants):
        spec.geom(OBJECT_GEOM).meshname = v.mesh_name
        spec.geom(OBJECT_GEOM).solref = list(assets[v.object_name].solref)
        model = spec.compile()
        if k == 0:
            mjm = model
        gid = model.geom(OBJECT_GEOM).id
        bid = model.body(OBJECT_BODY).id
        for name, kind in VARIANT_FIELDS:
            rows[name].append(np.array(getattr(model, name)[gid if kind == "geom" else bid]))
    spec.geom(OBJECT_GEOM).meshname = variants[0].mesh_name
    spec.geom(OBJECT_GEOM).solref = list(assets[variants[0].object_name].solref)
    assert mjm is not None
    obj_body = mjm.body(OBJECT_BODY).id
    hand_geoms = np.array([g for g in range(mjm.ngeom) if mjm.geom_bodyid[g] != obj_body], dtype=np.int64)
    return Scene(
        config=cfg,
        mjm=mjm,
        variants=tuple(variants),
        assets=assets,
        variant_rows={k: np.stack(v) for k, v in rows.items()},
        object_body=obj_body,
        object_geom=mjm.geom(OBJECT_GEOM).id,
        object_qpos=int(mjm.jnt_qposadr[mjm.body_jntadr[obj_body]]),
        object_dof=int(mjm.jnt_dofadr[mjm.body_jntadr[obj_body]]),
        hand_geoms=hand_geoms,
        fingertip_sites=np.array([mjm.site(s).id for s in fingertip_site_names()], dtype=np.int64),
        fingertip_geoms=np.array([mjm.geom(s).id for s in fingertip_site_names()], dtype=np.int64),
    )
