"""Convex decomposition of a non-convex object's collision shape (CoACD), cached on disk.

MuJoCo collides a mesh geom as its convex hull, so a torus, a mug or a ring collides as a
solid lump unless its shape is split into convex parts, each one mesh geom of the object
body. :func:`decompose` calls CoACD (``pip install "dexhier[decompose]"``), a maintained
approximate convex decomposition whose parts follow the surface's concave regions (the hole
of a torus stays open). It takes seconds per mesh, so :func:`cached_decomposition` keeps the
parts in an ``.npz`` file keyed by a hash of the mesh and the settings: rebuilding a scene
reads the file, and a changed mesh or setting decomposes again. The parts are computed once at
the object's nominal size (CoACD normalises the mesh, so they scale with the object).

Example:
    >>> import trimesh
    >>> from dexhier.envs.decomposition import DecompositionConfig, decompose
    >>> torus = trimesh.creation.torus(major_radius=0.028, minor_radius=0.009)
    >>> parts = decompose(torus, DecompositionConfig(max_parts=8), name="torus")
    >>> 2 <= len(parts) <= 8
    True
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

log = logging.getLogger(__name__)

MAX_PARTS = 32  # every part is a geom of every world's object body, parked or live
INSTALL_HINT = 'pip install "dexhier[decompose]"'


@dataclass(frozen=True)
class DecompositionConfig:
    """How CoACD splits a non-convex object into convex collision parts."""

    threshold: float = 0.05
    """CoACD's concavity threshold in (0, 1], relative to the mesh's size: a part is split
    again while it deviates from its hull by more. Lower follows concave details more closely
    with more parts."""

    max_parts: int = 16
    """The most convex parts (1..``MAX_PARTS``): CoACD merges its parts down to this many.
    Each part is one mesh geom in every world, so more parts cost collision time."""

    seed: int = 0
    """Seed of CoACD's tree search: the same mesh and settings give the same parts."""

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise ValueError(f"DecompositionConfig.threshold must be in (0, 1], got {self.threshold}")
        if not 1 <= self.max_parts <= MAX_PARTS:
            raise ValueError(f"DecompositionConfig.max_parts must be in [1, {MAX_PARTS}] (each part is a geom "
                             f"in every world), got {self.max_parts}")


def _coacd():
    try:
        import coacd
    except ImportError as exc:
        raise ImportError(f"a convex decomposition (ObjectSpec collision='decompose') needs CoACD: {INSTALL_HINT} "
                          "(or pip install coacd), or use collision='hull'") from exc
    return coacd


def decompose(mesh: trimesh.Trimesh, config: DecompositionConfig, *, name: str) -> tuple[np.ndarray, ...]:
    """The vertices of each convex part of ``mesh`` (CoACD), in the mesh's frame and units.

    Raises:
        ImportError: CoACD is not installed (with the extra to install).
        ValueError: more parts than ``config.max_parts`` or a degenerate part (see
            :func:`check_parts`).
    """
    coacd = _coacd()
    coacd.set_log_level("error")
    raw = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)),
                          threshold=config.threshold, max_convex_hull=config.max_parts, seed=config.seed)
    parts = tuple(np.asarray(v, dtype=np.float64) for v, _ in raw)
    check_parts(parts, mesh, config, name=name)
    return parts


def check_parts(parts: tuple[np.ndarray, ...], mesh: trimesh.Trimesh, config: DecompositionConfig, *,
                name: str) -> None:
    """Raises ``ValueError`` unless there are 1..``config.max_parts`` parts, each a convex hull
    with volume (a flat or line-like part has no contact normal MuJoCo can use and fails its
    compiler with a less helpful message)."""
    if not parts:
        raise ValueError(f"object {name!r}: the convex decomposition has no parts; check the mesh")
    if len(parts) > config.max_parts:
        raise ValueError(f"object {name!r}: the convex decomposition has {len(parts)} parts, more than "
                         f"max_parts={config.max_parts}; raise DecompositionConfig.threshold (coarser parts) or "
                         f"max_parts (at most {MAX_PARTS})")
    size = float(np.max(mesh.extents))
    for k, verts in enumerate(parts):
        volume = _hull_volume(verts)
        if not volume > 1e-6 * size**3:
            raise ValueError(
                f"object {name!r}: convex part {k} of {len(parts)} is degenerate ({len(verts)} vertices, volume "
                f"{volume:.3g} m^3 for a {size:.3g} m object): flat or line-like; change "
                "DecompositionConfig.threshold or seed, or fix thin walls of the mesh")


def _hull_volume(verts: np.ndarray) -> float:
    if len(verts) < 4 or not np.isfinite(verts).all():
        return 0.0
    try:
        return float(trimesh.convex.convex_hull(verts).volume)
    except Exception:  # qhull rejects coplanar or collinear points
        return 0.0


def decomposition_key(mesh: trimesh.Trimesh, config: DecompositionConfig) -> str:
    """A hash of what the parts depend on: the mesh's vertices and faces and the settings."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    h.update(json.dumps(dataclasses.asdict(config), sort_keys=True).encode())
    return h.hexdigest()


def cached_decomposition(mesh: trimesh.Trimesh, config: DecompositionConfig, path: str | Path, *,
                         name: str) -> tuple[np.ndarray, ...]:
    """The parts of ``mesh`` read from ``path`` when it holds them for this mesh and these
    settings (CoACD is then not needed), else decomposed and written there."""
    path, key = Path(path), decomposition_key(mesh, config)
    if path.exists():
        with np.load(path, allow_pickle=False) as f:
            if str(f["key"]) == key:
                parts = tuple(np.split(f["vertices"], np.cumsum(f["counts"])[:-1]))
                check_parts(parts, mesh, config, name=name)
                return parts
        log.info("decomposition cache %s was made for another mesh or settings of %r: decomposing again", path, name)
    parts = decompose(mesh, config, name=name)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, key=key, vertices=np.concatenate(parts), counts=np.array([len(p) for p in parts]),
                        config=json.dumps(dataclasses.asdict(config)), coacd=importlib.metadata.version("coacd"))
    tmp.replace(path)
    return parts
