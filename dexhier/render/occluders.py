"""Hand occluders: analytic boxes, capsules and spheres that hide the object from the camera."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from dexhier.render.geometry import PRIM_BOX, PRIM_CAPSULE, PRIM_SPHERE

__all__ = ["OccluderSet", "occluders_from_mujoco"]

_MJ_TO_PRIM = {
    int(mujoco.mjtGeom.mjGEOM_BOX): PRIM_BOX,
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): PRIM_CAPSULE,
    int(mujoco.mjtGeom.mjGEOM_SPHERE): PRIM_SPHERE,
}
_NAMES = {"box": PRIM_BOX, "capsule": PRIM_CAPSULE, "sphere": PRIM_SPHERE}


@dataclass(frozen=True)
class OccluderSet:
    """G occluder primitives, with MuJoCo ``geom_size`` semantics, and where their poses live.

    Args:
        prim: int32 [G] primitive codes (``geometry.PRIM_BOX``/``PRIM_CAPSULE``/``PRIM_SPHERE``).
        size: float32 [G, 3]: box half-sizes; capsule (radius, half-length along local z, -);
            sphere (radius, -, -).
        geom_ids: int32 [G] column of each occluder in the ``geom_xpos [N, ngeom, 3]`` /
            ``geom_xmat [N, ngeom, 3, 3]`` arrays passed to ``DepthRenderer.render``.
        num_geoms: ngeom, the second dimension those arrays must have.

    Example:
        >>> occ = OccluderSet.from_lists(["box", "capsule"], [[0.01, 0.01, 0.02], [0.012, 0.01, 0]])
        >>> occ.prim.tolist(), occ.geom_ids.tolist(), occ.num_geoms
        ([0, 1], [0, 1], 2)
    """

    prim: np.ndarray
    size: np.ndarray
    geom_ids: np.ndarray
    num_geoms: int

    def __post_init__(self) -> None:
        g = self.prim.shape[0]
        if self.prim.shape != (g,) or self.geom_ids.shape != (g,) or self.size.shape != (g, 3):
            raise ValueError(
                "prim [G], size [G, 3] and geom_ids [G] must agree, got "
                f"{self.prim.shape}, {self.size.shape}, {self.geom_ids.shape}"
            )
        bad = set(self.prim.tolist()) - set(_NAMES.values())
        if bad:
            raise ValueError(f"unknown primitive codes {sorted(bad)}; use box/capsule/sphere")
        if g and (self.geom_ids.min() < 0 or self.geom_ids.max() >= self.num_geoms):
            raise ValueError(f"geom_ids must lie in [0, num_geoms={self.num_geoms}), got {self.geom_ids}")
        if np.any(self.size[:, 0] <= 0.0):
            raise ValueError("every occluder needs a positive first size (half-size or radius)")

    @property
    def count(self) -> int:
        return int(self.prim.shape[0])

    @staticmethod
    def from_lists(
        kinds: Sequence[str],
        sizes: Sequence[Sequence[float]],
        *,
        geom_ids: Sequence[int] | None = None,
        num_geoms: int | None = None,
    ) -> OccluderSet:
        """Build from names ("box", "capsule", "sphere") and sizes; ids default to 0..G-1."""
        unknown = [k for k in kinds if k not in _NAMES]
        if unknown:
            raise ValueError(f"unknown occluder kinds {unknown}; use one of {sorted(_NAMES)}")
        size = np.zeros((len(kinds), 3), dtype=np.float32)
        for k, s in enumerate(sizes):
            size[k, : len(s)] = s
        ids = np.arange(len(kinds)) if geom_ids is None else np.asarray(geom_ids)
        return OccluderSet(
            prim=np.array([_NAMES[k] for k in kinds], dtype=np.int32),
            size=size,
            geom_ids=ids.astype(np.int32),
            num_geoms=int(len(kinds) if num_geoms is None else num_geoms),
        )

    @staticmethod
    def empty(num_geoms: int = 0) -> OccluderSet:
        """No occluders (the object is never hidden)."""
        return OccluderSet(
            prim=np.zeros(0, np.int32), size=np.zeros((0, 3), np.float32),
            geom_ids=np.zeros(0, np.int32), num_geoms=num_geoms,
        )  # fmt: skip


def occluders_from_mujoco(model: mujoco.MjModel, geom_ids: Sequence[int | str]) -> OccluderSet:
    """Occluders for the given geoms (ids or names) of a MuJoCo model.

    Raises ValueError for geom types other than box, capsule and sphere (for a mesh finger,
    list its primitive collision geoms instead).
    """
    ids = []
    for g in geom_ids:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) if isinstance(g, str) else int(g)
        if gid < 0 or gid >= model.ngeom:
            raise ValueError(f"geom {g!r} is not in the model (ngeom={model.ngeom})")
        ids.append(gid)
    prim = []
    for gid in ids:
        t = int(model.geom_type[gid])
        if t not in _MJ_TO_PRIM:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, gid)
            raise ValueError(
                f"geom {gid} ({name}) has type {mujoco.mjtGeom(t).name}; occluders must be "
                "boxes, capsules or spheres"
            )
        prim.append(_MJ_TO_PRIM[t])
    return OccluderSet(
        prim=np.array(prim, dtype=np.int32),
        size=np.asarray(model.geom_size[ids], dtype=np.float32).reshape(len(ids), 3),
        geom_ids=np.array(ids, dtype=np.int32),
        num_geoms=int(model.ngeom),
    )
