"""Experiment: MuJoCo Warp's narrow phase with its broad-phase candidates grouped by pair type.

MuJoCo Warp launches one convex (GJK/EPA) kernel per geom-pair type, and every thread of it
walks the pooled candidate list, skipping candidates of other types. The broad phase writes
that list in world order, so in a grasp about half the lanes of each warp in the BOX-MESH
kernel hold other pair types and idle while their neighbours run GJK (CPU count, 32 worlds:
13.3 candidates per world, 6.9 of them BOX-MESH, 3.4 CAPSULE-MESH). A stable sort of the
candidates by pair type before the narrow phase keeps each warp on one pair type; the
contacts are the same, only their order in the pool changes.

This patches a private MuJoCo Warp function (pinned 4.0.0) for the process, so it lives in
the benchmarks as a measured experiment, not in the library:

    with grouped_candidates():
        env = RotationEnv(...)   # graphs captured inside keep the sort
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
import warp as wp
from mujoco_warp._src import collision_driver

_NTYPES = 16  # > number of MuJoCo geom types, so type1 * _NTYPES + type2 is unique


def _sort_by_pair_type(m, d, ctx) -> None:
    """Stable-sorts the first ``ncollision`` broad-phase candidates by (type1, type2) in place."""
    wp_device = d.ncollision.device
    device = wp.device_to_torch(wp_device)
    # torch on Warp's current stream: inside a capture it is the capture stream, and eager
    # steps stay ordered after the broad phase
    on_warp_stream = (torch.cuda.stream(torch.cuda.ExternalStream(wp.get_stream(wp_device).cuda_stream, device=device))
                      if wp_device.is_cuda else contextlib.nullcontext())
    with on_warp_stream:
        pair = wp.to_torch(ctx.collision_pair)  # [naconmax, 2] int32, rows past ncollision are stale
        pairid = wp.to_torch(ctx.collision_pairid)
        world = wp.to_torch(ctx.collision_worldid)
        gtype = wp.to_torch(m.geom_type).long()
        g = pair.long().clamp(0, gtype.numel() - 1)
        key = gtype[g[:, 0]] * _NTYPES + gtype[g[:, 1]]
        live = torch.arange(key.numel(), device=device) < wp.to_torch(d.ncollision)[0]
        key = torch.where(live, key, _NTYPES * _NTYPES)
        order = torch.sort(key, stable=True).indices
        for a in (pair, pairid, world):
            a.copy_(a[order])


@contextlib.contextmanager
def grouped_candidates() -> Iterator[None]:
    """Runs MuJoCo Warp's narrow phase on type-sorted candidates while the context is open."""
    original = collision_driver._narrowphase

    def narrowphase(m, d, ctx):
        _sort_by_pair_type(m, d, ctx)
        original(m, d, ctx)

    collision_driver._narrowphase = narrowphase
    try:
        yield
    finally:
        collision_driver._narrowphase = original
