"""The env's depth camera: the Warp renderer fed from the simulation, plus the noise model."""

from __future__ import annotations

import torch

from dexhier.envs.config import InHandConfig
from dexhier.envs.sim import BatchedSim
from dexhier.render import DepthNoise, DepthRenderer, sample_surface_points


class EnvDepthCamera:
    """Renders ``[N, 1, H, W]`` segmented object depth (metres, 0 = background) per step.

    The hand's collision boxes and capsules occlude the object; each variant's render mesh is
    sampled once at construction (seeded by the variant index, so it is reproducible). All
    buffers are allocated here, so ``render`` and ``reset`` can run inside captured graphs.

    Args:
        sim: the batched simulation (poses are read from its views).
        config: the env config (``depth_renderer``, ``depth_noise``, ``depth_points``).
        generator: the env's generator (camera randomization and noise).
    """

    def __init__(self, sim: BatchedSim, config: InHandConfig, generator: torch.Generator) -> None:
        scene, n, dev = sim.scene, sim.config.num_worlds, sim.torch_device
        samples = [sample_surface_points(scene.assets[v.object_name].scaled(v.scale)[0], config.depth_points, seed=k)
                   for k, v in enumerate(scene.variants)]
        self.sim = sim
        self.renderer = DepthRenderer.from_mujoco(
            scene.mjm, num_worlds=n, occluder_geoms=[int(g) for g in scene.hand_geoms], samples=samples,
            config=config.depth_renderer, device=dev, generator=generator)
        cam = config.depth_renderer.camera
        self.noise = DepthNoise(config.depth_noise, num_worlds=n, height=cam.height, width=cam.width,
                                device=dev, generator=generator)
        self._pos = torch.zeros(n, 3, device=dev)
        self._quat = torch.zeros(n, 4, device=dev)
        self._variant = sim.variant_ids.to(torch.int32)

    @property
    def depth(self) -> torch.Tensor:
        return self.renderer.depth

    def reset(self, mask: torch.Tensor) -> None:
        self.renderer.camera.reset(mask)
        self.noise.reset(mask)

    def render(self, worlds: torch.Tensor | None = None) -> torch.Tensor:
        """Renders every world, or only those of ``worlds`` (bool [N]; a reset's worlds: the
        others keep their images)."""
        pos, quat = self.sim.object_pose()
        self._pos.copy_(pos)  # contiguous buffers with fixed addresses for the kernels
        self._quat.copy_(quat)
        self.renderer.render(self.sim.d.geom_xpos, self.sim.d.geom_xmat, self._pos, self._quat, self._variant,
                             worlds=worlds)  # fmt: skip
        return self.noise.apply(self.renderer.depth, worlds)
