"""Depth sensor noise applied in place to rendered segmented depth (all terms off by default).

Every buffer is allocated at construction and ``apply`` only runs in-place torch ops on them
(``normal_``/``uniform_`` with the generator, ``mul_``, ``masked_fill_``, ``torch.where(out=)``),
so it can sit inside a torch CUDA graph (register the generator with the graph then).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dexhier.render.world_mask import check_world_mask

__all__ = ["DepthNoiseConfig", "DepthNoise"]


@dataclass(frozen=True)
class DepthNoiseConfig:
    """Noise terms; a zero value turns that term off.

    Args:
        gaussian_std: per-frame, per-pixel Gaussian noise on object pixels (metres).
        scale_std: per-episode multiplicative noise: depth *= 1 + N(0, scale_std).
        offset_std: per-episode additive noise on object pixels (metres).
        dropout_prob: per-frame probability that an object pixel is dropped (set to 0), as
            segmentation misses.
        false_positive_prob: per-frame probability that a background pixel is set to a depth
            drawn from U(false_positive_depth), as segmentation false positives.
        false_positive_depth: (low, high) metres of the false-positive depths.
        frame_failure_prob: per-frame probability that a world's whole image is zeroed.
    """

    gaussian_std: float = 0.0
    scale_std: float = 0.0
    offset_std: float = 0.0
    dropout_prob: float = 0.0
    false_positive_prob: float = 0.0
    false_positive_depth: tuple[float, float] = (0.15, 0.45)
    frame_failure_prob: float = 0.0

    def __post_init__(self) -> None:
        for name in ("gaussian_std", "scale_std", "offset_std"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("dropout_prob", "false_positive_prob", "frame_failure_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {getattr(self, name)}")
        lo, hi = self.false_positive_depth
        if not 0.0 < lo <= hi:
            raise ValueError(f"false_positive_depth must be (low, high) with 0 < low <= high, got {self.false_positive_depth}")


class DepthNoise:
    """Applies :class:`DepthNoiseConfig` to depth images [N, 1, H, W] in place.

    Args:
        config: the noise terms.
        num_worlds, height, width: image batch shape.
        device: torch device of the images.
        generator: torch.Generator on ``device`` (default: seeded with 0, deterministic).

    Example:
        >>> noise = DepthNoise(DepthNoiseConfig(gaussian_std=0.001), num_worlds=2, height=4, width=4)
        >>> depth = torch.full((2, 1, 4, 4), 0.3)
        >>> noise.reset()
        >>> _ = noise.apply(depth)
    """

    def __init__(
        self,
        config: DepthNoiseConfig,
        *,
        num_worlds: int,
        height: int,
        width: int,
        device: str | torch.device = "cpu",
        generator: torch.Generator | None = None,
    ) -> None:
        self.config = config
        self.shape = (num_worlds, 1, height, width)
        self.device = torch.device(device)
        self.generator = generator or torch.Generator(device=self.device).manual_seed(0)
        f32 = {"dtype": torch.float32, "device": self.device}
        self.scale = torch.ones(num_worlds, 1, 1, 1, **f32)
        self.offset = torch.zeros(num_worlds, 1, 1, 1, **f32)
        self._pix = torch.zeros(self.shape, **f32)
        self._frame = torch.zeros(num_worlds, 1, 1, 1, **f32)
        self._obj = torch.zeros(self.shape, dtype=torch.bool, device=self.device)
        self._hit = torch.zeros(self.shape, dtype=torch.bool, device=self.device)
        self._ep = torch.zeros(num_worlds, 1, 1, 1, **f32)
        self.active = any(v > 0 for v in (config.gaussian_std, config.scale_std, config.offset_std,
                                          config.dropout_prob, config.false_positive_prob, config.frame_failure_prob))
        # the images of worlds a partial apply leaves alone (only when some term is on)
        self._kept = torch.zeros(self.shape if self.active else (0,), **f32)

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Resample the per-episode scale/offset for worlds in ``mask`` (bool [N]; None = all)."""
        cfg, g = self.config, self.generator
        keep = None if mask is None else check_world_mask(mask, self.shape[0]).view(-1, 1, 1, 1)
        for buf, std, base in ((self.scale, cfg.scale_std, 1.0), (self.offset, cfg.offset_std, 0.0)):
            self._ep.normal_(base, std, generator=g)
            if keep is None:
                buf.copy_(self._ep)
            else:
                torch.where(keep, self._ep, buf, out=buf)

    def apply(self, depth: torch.Tensor, worlds: torch.Tensor | None = None) -> torch.Tensor:
        """Add the configured noise to ``depth`` [N, 1, H, W] in place and return it; with
        ``worlds`` (bool [N]) only to those worlds' images (the random draws are the same)."""
        if tuple(depth.shape) != self.shape:
            raise ValueError(f"depth must be {self.shape}, got {tuple(depth.shape)}")
        if worlds is not None:
            check_world_mask(worlds, self.shape[0], name="worlds")
        if not self.active:
            return depth
        if worlds is not None:
            self._kept.copy_(depth)
        self._noise(depth)
        if worlds is not None:
            torch.where(worlds.view(-1, 1, 1, 1), depth, self._kept, out=depth)
        return depth

    def _noise(self, depth: torch.Tensor) -> None:
        cfg, g = self.config, self.generator
        torch.gt(depth, 0.0, out=self._obj)
        if cfg.scale_std > 0.0 or cfg.offset_std > 0.0:
            depth.mul_(self.scale)
            depth.add_(self._obj * self.offset)
        if cfg.gaussian_std > 0.0:
            self._pix.normal_(0.0, cfg.gaussian_std, generator=g)
            depth.addcmul_(self._pix, self._obj)
        if cfg.scale_std > 0.0 or cfg.offset_std > 0.0 or cfg.gaussian_std > 0.0:
            # noise must not turn an object pixel into "background"
            torch.where(self._obj, depth.clamp_min(1e-4), depth, out=depth)
        if cfg.dropout_prob > 0.0:
            self._pix.uniform_(generator=g)
            torch.lt(self._pix, cfg.dropout_prob, out=self._hit)
            depth.masked_fill_(self._hit, 0.0)
        if cfg.false_positive_prob > 0.0:
            self._pix.uniform_(generator=g)
            torch.lt(self._pix, cfg.false_positive_prob, out=self._hit)
            self._hit.logical_and_(~self._obj)
            lo, hi = cfg.false_positive_depth
            self._pix.uniform_(lo, hi, generator=g)
            torch.where(self._hit, self._pix, depth, out=depth)
        if cfg.frame_failure_prob > 0.0:
            self._frame.uniform_(generator=g)
            depth.mul_(self._frame >= cfg.frame_failure_prob)
