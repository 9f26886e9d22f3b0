"""The batched segmented-depth renderer: object surfels into a z-buffer, hand primitives occlude.

See ``kernels.py`` for the four launches of a frame and why hand occlusion is analytic.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch
import warp as wp

from dexhier.render import kernels as K
from dexhier.render.camera import CameraConfig, PinholeCamera, resolve_device
from dexhier.render.occluders import OccluderSet, occluders_from_mujoco
from dexhier.render.sampling import MAX_SPLAT_SCALE, SurfaceSamples, pack_variants
from dexhier.render.world_mask import check_world_mask
from dexhier.render.wparrays import as_warp, warp_device

__all__ = ["DepthRendererConfig", "DepthRenderer"]


@dataclass(frozen=True)
class DepthRendererConfig:
    """Options of :class:`DepthRenderer`.

    Args:
        camera: camera model (resolution, pose, FOV range, pose noise).
        splat_scale: surfel disk radius as a multiple of the variant's sample ``spacing``
            (its covering radius), plus each sample's ``extra_radius`` (the growth that keeps
            disks clipped at sharp edges covering, ``cover.py``). >= 1 leaves no holes (the
            sampler checks the cover at 1); larger values only cost time, since oriented disks
            barely grow the silhouette.
        quantum: depth quantisation of the integer z-buffer (metres); 1e-5 = 0.01 mm.
        max_depth: the far clip (metres): surfaces farther away are not drawn (depth 0, like
            the background). It must fit the int32 z-buffer: ``max_depth / quantum < 2**31``.
        fast_math: compile the per-pixel kernels (splat, resolve) with CUDA fast math:
            approximate division and square root, faster at the same IoU and median error.
            ``None`` (default): on for CUDA, off on the CPU. ``True`` is CUDA only (the CPU
            compiler has no such mode, so it is refused there rather than silently ignored);
            ``False`` keeps the precise kernels everywhere.
    """

    camera: CameraConfig = field(default_factory=CameraConfig)
    splat_scale: float = 1.5
    quantum: float = 1.0e-5
    max_depth: float = 10.0
    fast_math: bool | None = None

    def __post_init__(self) -> None:
        if not (0.5 <= self.splat_scale <= MAX_SPLAT_SCALE):
            raise ValueError(
                f"splat_scale must be in [0.5, {MAX_SPLAT_SCALE}] (the sampler's clip lines reach "
                f"that far), got {self.splat_scale}"
            )
        if self.quantum <= 0.0:
            raise ValueError(f"quantum must be > 0 metres, got {self.quantum}")
        if self.max_depth / self.quantum >= 2.0**31 - 2:
            raise ValueError(
                f"max_depth / quantum = {self.max_depth / self.quantum:.3g} overflows the int32 "
                "z-buffer; lower max_depth or raise quantum"
            )


class DepthRenderer:
    """Segmented object depth for N worlds: [N, 1, H, W] float32 metres, 0 = background/hand.

    Args:
        num_worlds: N.
        samples: one :class:`SurfaceSamples` per object variant (V), in the object body frame.
        occluders: the hand's primitives (:class:`OccluderSet`); ``OccluderSet.empty()`` for none.
        config: :class:`DepthRendererConfig`.
        device: torch device ("cpu", "cuda", "cuda:1"); Warp runs on the matching device.
        generator: torch.Generator for the camera randomization (default: seeded with 0).

    ``render(geom_xpos, geom_xmat, obj_pos, obj_quat, variant, worlds=None)`` takes, per world, the geom
    poses ``[N, ngeom, 3]`` / ``[N, ngeom, 3, 3]`` (MuJoCo Warp's ``d.geom_xpos``/``d.geom_xmat``,
    Warp arrays or torch tensors), the object body pose ``[N, 3]`` and quaternion wxyz
    ``[N, 4]`` (``d.xpos[:, body]``/``d.xquat[:, body]``) and the variant index ``[N]``
    (int32 or int64); ``worlds`` (bool ``[N]``) draws only those worlds and leaves the other
    images as they are. It launches kernels only, writes into ``self.depth`` (allocated once)
    and returns it, so it can be captured in a CUDA graph: pass the same arrays at every call
    then.
    The camera (``self.camera``) is per world; call ``self.camera.reset(mask)`` on episode reset.

    Example:
        >>> import trimesh, torch
        >>> from dexhier.render import sample_surface_points
        >>> s = sample_surface_points(trimesh.creation.icosphere(radius=0.03), 1024)
        >>> cfg = DepthRendererConfig(camera=CameraConfig(pos_std=0.0, rot_std=0.0))
        >>> r = DepthRenderer(num_worlds=2, samples=[s], occluders=OccluderSet.empty(), config=cfg)
        >>> pos = torch.tensor([[0.0, 0.0, 0.65]] * 2); quat = torch.tensor([[1.0, 0, 0, 0]] * 2)
        >>> depth = r.render(None, None, pos, quat, torch.zeros(2, dtype=torch.int32))
        >>> depth.shape, bool((depth > 0).any())
        (torch.Size([2, 1, 64, 64]), True)
    """

    def __init__(
        self,
        *,
        num_worlds: int,
        samples: Sequence[SurfaceSamples],
        occluders: OccluderSet,
        config: DepthRendererConfig | None = None,
        device: str | torch.device = "cpu",
        generator: torch.Generator | None = None,
    ) -> None:
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be >= 1, got {num_worlds}")
        self.config = config = config or DepthRendererConfig()
        self.num_worlds = n = num_worlds
        self.device = resolve_device(device)
        self.wp_device = warp_device(self.device)
        if config.fast_math and self.device.type != "cuda":
            raise ValueError(f"DepthRendererConfig.fast_math=True is a CUDA compile option; on {self.device} it "
                             "would change nothing. Leave it None (on for CUDA only), set False, or render on CUDA.")
        # whether the kernels in use are the fast-math build (config None: CUDA yes, CPU no)
        self.fast_math = self.device.type == "cuda" if config.fast_math is None else config.fast_math
        self._splat = K.splat_objects_fast_math if self.fast_math else K.splat_objects
        self._resolve = K.resolve_fast_math if self.fast_math else K.resolve
        self.height, self.width = h, w = config.camera.height, config.camera.width
        self.occluders = occluders
        points, normals, counts, spacing, clips, curv, extra_radius = pack_variants(list(samples))
        self.num_variants = points.shape[0]
        self.num_points = points.shape[1]
        dev = self.wp_device
        self._points = wp.array(points, dtype=wp.vec3, device=dev)
        self._normals = wp.array(normals, dtype=wp.vec3, device=dev)
        self._clip0 = wp.array(np.ascontiguousarray(clips[:, :, 0]), dtype=wp.vec4, device=dev)
        self._clip1 = wp.array(np.ascontiguousarray(clips[:, :, 1]), dtype=wp.vec4, device=dev)
        self._curv = wp.array(curv, dtype=wp.float32, device=dev)
        self._counts = wp.array(counts, dtype=wp.int32, device=dev)
        self._spacing = spacing
        radius = config.splat_scale * spacing[:, None] + extra_radius
        self._radius = wp.array(np.ascontiguousarray(radius, dtype=np.float32), dtype=wp.float32, device=dev)

        self.camera = PinholeCamera(config.camera, n, device=self.device, generator=generator)
        self._cam_pos = wp.from_torch(self.camera.pos, dtype=wp.vec3)
        self._cam_rot = wp.from_torch(self.camera.rot, dtype=wp.mat33)
        self._intr = wp.from_torch(self.camera.intrinsics, dtype=wp.vec4)

        g = occluders.count
        self._occ_prim = wp.array(occluders.prim, dtype=wp.int32, device=dev)
        self._occ_size = wp.array(occluders.size, dtype=wp.vec3, device=dev)
        self._occ_geom = wp.array(occluders.geom_ids, dtype=wp.int32, device=dev)
        gg = max(g, 1)
        self._occ_rot = wp.zeros((n, gg), dtype=wp.mat33, device=dev)
        self._occ_origin = wp.zeros((n, gg), dtype=wp.vec3, device=dev)
        self._occ_rect = wp.zeros((n, gg), dtype=wp.vec4i, device=dev)
        self._occ_zmin = wp.zeros((n, gg), dtype=wp.float32, device=dev)

        self._obj_rot = wp.zeros(n, dtype=wp.mat33, device=dev)
        self._obj_pos = wp.zeros(n, dtype=wp.vec3, device=dev)
        self._variant = wp.zeros(n, dtype=wp.int32, device=dev)
        self._ray_coef = wp.zeros(n, dtype=wp.vec4, device=dev)
        self._all_drawn = wp.ones(n, dtype=wp.int32, device=dev)
        self._drawn = wp.ones(n, dtype=wp.int32, device=dev)  # a copy of the caller's ``worlds``
        self._drawn_t = wp.to_torch(self._drawn)
        self._zbuf = wp.full((n, h * w), K.ZBUF_EMPTY, dtype=wp.int32, device=dev)
        self.depth = torch.zeros(n, 1, h, w, dtype=torch.float32, device=self.device)
        self._depth_wp = wp.from_torch(self.depth.view(n, h * w))

    @classmethod
    def from_mujoco(
        cls,
        model: mujoco.MjModel,
        *,
        num_worlds: int,
        occluder_geoms: Sequence[int | str],
        samples: Sequence[SurfaceSamples],
        config: DepthRendererConfig | None = None,
        device: str | torch.device = "cpu",
        generator: torch.Generator | None = None,
    ) -> DepthRenderer:
        """Build from a MuJoCo model: ``occluder_geoms`` (ids or names; boxes, capsules, spheres)
        index the model's geoms, so ``render`` takes ``d.geom_xpos``/``d.geom_xmat`` as they are.
        """
        return cls(
            num_worlds=num_worlds,
            samples=samples,
            occluders=occluders_from_mujoco(model, occluder_geoms),
            config=config,
            device=device,
            generator=generator,
        )

    def render(self, geom_xpos, geom_xmat, obj_pos, obj_quat, variant, worlds=None) -> torch.Tensor:
        """Render all worlds, or those of the bool ``[N]`` tensor ``worlds``; returns
        ``self.depth`` [N, 1, H, W] (overwritten next call).

        ``geom_xpos``/``geom_xmat`` may be None when there are no occluders.
        """
        n, dev = self.num_worlds, self.wp_device
        drawn = self._all_drawn
        if worlds is not None:
            check_world_mask(worlds, n, name="worlds")
            self._drawn_t.copy_(worlds)
            drawn = self._drawn
        obj_pos = as_warp(obj_pos, wp.vec3, (n,), dev, "obj_pos")
        obj_quat = as_warp(obj_quat, wp.vec4, (n,), dev, "obj_quat")
        variant = as_warp(variant, None, (n,), dev, "variant")
        wp.launch(
            K.world_prep, dim=n, device=dev,
            inputs=[self._cam_pos, self._cam_rot, obj_pos, obj_quat, variant, self.num_variants, self._intr, drawn],
            outputs=[self._obj_rot, self._obj_pos, self._variant, self._ray_coef],
        )  # fmt: skip
        if self.occluders.count:
            ng = self.occluders.num_geoms
            xpos = as_warp(geom_xpos, wp.vec3, (n, ng), dev, "geom_xpos")
            xmat = as_warp(geom_xmat, wp.mat33, (n, ng), dev, "geom_xmat")
            wp.launch(
                K.occluder_prep, dim=(n, self.occluders.count), device=dev,
                inputs=[xpos, xmat, self._occ_geom, self._occ_prim, self._occ_size,
                        self._cam_pos, self._cam_rot, self._intr, self.width, self.height],
                outputs=[self._occ_rot, self._occ_origin, self._occ_rect, self._occ_zmin],
            )  # fmt: skip
        wp.launch(
            self._splat, dim=(n, self.num_points), device=dev,
            inputs=[self._points, self._normals, self._clip0, self._clip1, self._curv,
                    self._counts, self._radius, self._variant,
                    self._obj_rot, self._obj_pos, self._intr, self._ray_coef, self.width, self.height,
                    self.config.camera.znear, self.config.max_depth, 1.0 / self.config.quantum],
            outputs=[self._zbuf],
        )  # fmt: skip
        wp.launch(
            self._resolve, dim=(n, self.height * self.width), device=dev,
            inputs=[self._occ_prim, self._occ_size, self._occ_rot, self._occ_origin,
                    self._occ_rect, self._occ_zmin, self._ray_coef, self._variant, self.width,
                    self.config.quantum],
            outputs=[self._zbuf, self._depth_wp],
        )  # fmt: skip
        return self.depth

    def invalid_variants(self) -> int:
        """How many worlds of the last frame had a variant index outside [0, V) (host sync)."""
        return int((self._variant.numpy() == K.INVALID).sum())

    @property
    def spacing(self) -> np.ndarray:
        """Per-variant sample spacing [V] in metres (the unscaled surfel disk radius)."""
        return self._spacing.copy()
