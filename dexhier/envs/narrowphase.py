"""MuJoCo Warp's narrow phase on broad-phase candidates grouped by geom-pair type (opt-in).

MuJoCo Warp runs one convex (GJK/EPA) kernel per geom-pair type, and every thread of it
walks the pooled candidate list, skipping candidates of other types. The broad phase writes
that list in world order, so in a grasp about half the lanes of each warp of the BOX-MESH
kernel hold other pair types and idle while their neighbours run GJK (CPU count over 32
worlds: 13.3 candidates per world, 6.9 BOX-MESH, 3.4 CAPSULE-MESH). A stable sort of the
candidates by pair type, between the broad and the narrow phase, keeps each warp on one pair
type. The contacts are the same; only their order in the pool (and so the solver's
summation order) changes.

MuJoCo Warp has no hook there, so ``enable_grouped_candidates`` wraps its private
``collision_driver._narrowphase`` once per process (checked against the pinned 4.0.0). The
wrapper sorts only for the ``Data`` objects registered here and leaves every other
simulation in the process as it was.
"""

from __future__ import annotations

import contextlib
import logging
import weakref

import mujoco_warp
import torch
import warp as wp
from mujoco_warp._src import collision_driver

log = logging.getLogger(__name__)

SUPPORTED_MUJOCO_WARP = ("4.0.0",)
_NTYPES = 16  # more than MuJoCo's geom types, so type1 * _NTYPES + type2 is unique per pair type
# id -> Data (weakly held: a dropped simulation leaves the registry; Data is unhashable)
_grouped: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def enable_grouped_candidates(d: mujoco_warp.Data) -> None:
    """Makes every later collision pass of ``d`` run on type-grouped candidates.

    Raises:
        RuntimeError: on a MuJoCo Warp other than ``SUPPORTED_MUJOCO_WARP``, whose private
            collision driver this relies on; turn ``SceneConfig.group_candidates`` off there.
    """
    version = getattr(mujoco_warp, "__version__", "unknown")
    if version not in SUPPORTED_MUJOCO_WARP:
        raise RuntimeError(f"SceneConfig.group_candidates wraps MuJoCo Warp's private narrow-phase driver, "
                           f"checked on {SUPPORTED_MUJOCO_WARP}; this is {version}. Set "
                           "SceneConfig(group_candidates=False) or pin mujoco-warp.")
    if not getattr(collision_driver._narrowphase, "_dexhier_grouped", False):
        original = collision_driver._narrowphase

        def narrowphase(m, data, ctx):
            if _grouped.get(id(data)) is data:
                sort_candidates_by_pair_type(m, data, ctx)
            original(m, data, ctx)

        narrowphase._dexhier_grouped = True
        collision_driver._narrowphase = narrowphase
        log.info("MuJoCo Warp's narrow phase now sorts candidates by pair type for registered simulations")
    _grouped[id(d)] = d


def sort_candidates_by_pair_type(m: mujoco_warp.Model, d: mujoco_warp.Data, ctx) -> None:
    """Stable-sorts the first ``d.ncollision`` broad-phase candidates in ``ctx`` by pair type.

    Capturable: fixed shapes, no host read of ``ncollision``. Torch runs on Warp's current
    stream, so eager steps stay ordered after the broad phase and a capture records it.
    """
    wp_device = d.ncollision.device
    device = wp.device_to_torch(wp_device)
    on_warp_stream = (torch.cuda.stream(torch.cuda.ExternalStream(wp.get_stream(wp_device).cuda_stream,
                                                                  device=device))
                      if wp_device.is_cuda else contextlib.nullcontext())
    with on_warp_stream:
        pair = wp.to_torch(ctx.collision_pair)  # [naconmax, 2]; rows past ncollision are stale
        pairid = wp.to_torch(ctx.collision_pairid)
        world = wp.to_torch(ctx.collision_worldid)
        gtype = wp.to_torch(m.geom_type).long()
        g = pair.long().clamp(0, gtype.numel() - 1)
        key = gtype[g[:, 0]] * _NTYPES + gtype[g[:, 1]]
        live = torch.arange(key.numel(), device=device) < wp.to_torch(d.ncollision)[0]
        key = torch.where(live, key, _NTYPES * _NTYPES)  # stale rows last
        order = torch.sort(key, stable=True).indices  # stable: world order within a type
        for a in (pair, pairid, world):
            a.copy_(a[order])
