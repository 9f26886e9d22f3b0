"""dexhier.render: batched segmented depth of the object, occluded by the hand, on Warp.

Entry points: :class:`DepthRenderer` (with :meth:`DepthRenderer.from_mujoco`),
:func:`sample_surface_points`, :class:`CameraConfig`/:class:`PinholeCamera`,
:class:`DepthNoiseConfig`/:class:`DepthNoise`, and the MuJoCo ray-cast reference
:func:`raycast_depth` used by the tests and the benchmark.
"""

from dexhier.render.camera import CameraConfig, PinholeCamera, look_at_rotation
from dexhier.render.noise import DepthNoise, DepthNoiseConfig
from dexhier.render.occluders import OccluderSet, occluders_from_mujoco
from dexhier.render.reference import depth_metrics, raycast_depth, silhouette_interior
from dexhier.render.renderer import DepthRenderer, DepthRendererConfig
from dexhier.render.sampling import SurfaceSamples, pack_variants, sample_surface_points

__all__ = [
    "CameraConfig",
    "DepthNoise",
    "DepthNoiseConfig",
    "DepthRenderer",
    "DepthRendererConfig",
    "OccluderSet",
    "PinholeCamera",
    "SurfaceSamples",
    "depth_metrics",
    "look_at_rotation",
    "occluders_from_mujoco",
    "pack_variants",
    "raycast_depth",
    "sample_surface_points",
    "silhouette_interior",
]
