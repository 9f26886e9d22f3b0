"""Per-world pinhole depth camera, randomised per episode (FOV, pose noise).

Conventions (the same as MuJoCo's cameras, so the MuJoCo references agree pixel for pixel):
the camera frame has x to the right, y up and looks along -z; ``rot`` is the camera-to-world
rotation whose columns are those axes in world coordinates (MuJoCo's ``cam_xmat``). Image row 0
is the top row; pixel (i, j) has its centre at (i + 0.5, j + 0.5) in pixel units; a camera-
frame point (x, y, z) lands at u = fx * x / (-z) + cx, v = cy - fy * y / (-z). Depth is
*planar*: the distance along the optical axis (-z), like MuJoCo's depth buffer.

``CameraConfig``'s defaults are HORA's sensor: its position, look-at and horizontal FOV
U(70°, 76°) spanning the whole image width. HORA then centre-crops 40x40 of its 80x60 image; the
in-hand envs render that crop directly (``dexhier.envs.config.HORA_DEPTH_CAMERA``: the FOV of
half the width, 64x64 pixels, aimed at the grasp), where the object fills about twice the
width it does under these defaults. The pose noise (``pos_std``, ``rot_std``) is ours, for
robustness to an imperfect camera calibration; HORA randomises the FOV only. Set both to 0
for HORA's camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from dexhier.render.world_mask import check_world_mask

__all__ = ["CameraConfig", "PinholeCamera", "look_at_rotation"]


@dataclass(frozen=True)
class CameraConfig:
    """Camera model shared by all worlds, with per-world randomization.

    Args:
        height, width: image size in pixels.
        position: nominal camera position in the world (metres). Default: HORA's depth camera
            for a hand base at (0, 0, 0.5).
        lookat: point the nominal camera looks at.
        up: world direction that appears up in the image (must not be parallel to the view).
        hfov_deg: (low, high) range of the horizontal field of view, sampled uniformly per world
            at each reset; pass (f, f) for a fixed FOV.
        pos_std: std of the per-episode position noise per axis (metres, world frame).
        rot_std: std of the per-episode rotation noise (radians, axis-angle per camera axis).
        znear: nearest depth that is drawn (metres).

    Example:
        >>> cfg = CameraConfig(height=64, width=64, hfov_deg=(73.0, 73.0), pos_std=0.0, rot_std=0.0)
        >>> cam = PinholeCamera(cfg, num_worlds=2)
        >>> tuple(cam.intrinsics.shape), tuple(cam.rot.shape)
        ((2, 4), (2, 3, 3))
    """

    height: int = 64
    width: int = 64
    position: tuple[float, float, float] = (0.14, 0.16, 0.81)
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.65)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    hfov_deg: tuple[float, float] = (70.0, 76.0)
    pos_std: float = 0.01
    rot_std: float = 0.03
    znear: float = 0.01

    def __post_init__(self) -> None:
        if self.height < 1 or self.width < 1:
            raise ValueError(f"height and width must be >= 1 pixel, got {self.height}x{self.width}")
        lo, hi = self.hfov_deg
        if not (0.0 < lo <= hi < 180.0):
            raise ValueError(f"hfov_deg must be (low, high) with 0 < low <= high < 180, got {self.hfov_deg}")
        if self.pos_std < 0.0 or self.rot_std < 0.0:
            raise ValueError(f"pos_std/rot_std must be >= 0, got {self.pos_std}, {self.rot_std}")
        if self.znear <= 0.0:
            raise ValueError(f"znear must be > 0 metres, got {self.znear}")
        fwd = torch.tensor(self.lookat) - torch.tensor(self.position)
        if float(fwd.norm()) < 1e-9:
            raise ValueError("position and lookat coincide; the camera needs a view direction")
        if float(torch.linalg.cross(fwd / fwd.norm(), torch.tensor(self.up)).norm()) < 1e-6:
            raise ValueError(f"up {self.up} is parallel to the view direction; choose another up")


def look_at_rotation(
    position: torch.Tensor, lookat: torch.Tensor, up: torch.Tensor
) -> torch.Tensor:
    """Camera-to-world rotation [..., 3, 3] (columns x right, y up, z backward)."""
    fwd = torch.nn.functional.normalize(lookat - position, dim=-1)
    x = torch.nn.functional.normalize(torch.linalg.cross(fwd, up.expand_as(fwd)), dim=-1)
    y = torch.linalg.cross(x, fwd)
    return torch.stack([x, y, -fwd], dim=-1)


def _axis_angle_to_matrix(v: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula for rotation vectors [N, 3] -> [N, 3, 3]."""
    theta = v.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    k = v / theta
    kx, ky, kz = k.unbind(-1)
    zero = torch.zeros_like(kx)
    kmat = torch.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], dim=-1).view(-1, 3, 3)
    s = torch.sin(theta)[..., None]
    c = torch.cos(theta)[..., None]
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand_as(kmat)
    return eye + s * kmat + (1.0 - c) * (kmat @ kmat)


def resolve_device(device: str | torch.device) -> torch.device:
    """``torch.device(device)``, with a bare "cuda" resolved to the current CUDA device, so two
    devices compare equal when tensors on them live on the same card."""
    device = torch.device(device)
    if device.type == "cuda" and device.index is None:
        return torch.device("cuda", torch.cuda.current_device())
    return device


class PinholeCamera:
    """Per-world camera state: pose, intrinsics, resampled per episode.

    Args:
        config: the :class:`CameraConfig`.
        num_worlds: N.
        device: torch device of the state tensors.
        generator: torch.Generator for the randomization (on ``device``); None draws a fixed
            seed 0 generator so the result is deterministic.

    Attributes (updated in place, never reallocated, so kernels/graphs may hold them):
        pos: float32 [N, 3] camera position (world).
        rot: float32 [N, 3, 3] camera-to-world rotation.
        intrinsics: float32 [N, 4] (fx, fy, cx, cy) in pixels.
        hfov_deg: float32 [N] horizontal FOV.

    Example:
        >>> cam = PinholeCamera(CameraConfig(), num_worlds=4)
        >>> cam.reset(torch.tensor([True, False, False, True]))
    """

    def __init__(
        self,
        config: CameraConfig,
        num_worlds: int,
        *,
        device: str | torch.device = "cpu",
        generator: torch.Generator | None = None,
    ) -> None:
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be >= 1, got {num_worlds}")
        self.config = config
        self.num_worlds = num_worlds
        self.device = resolve_device(device)
        if generator is None:
            generator = torch.Generator(device=self.device).manual_seed(0)
        elif resolve_device(generator.device) != self.device:
            raise ValueError(
                f"the camera generator is on {generator.device} but the camera on {self.device}: "
                f"pass torch.Generator(device={str(self.device)!r}).manual_seed(...)"
            )
        self.generator = generator
        f32 = {"dtype": torch.float32, "device": self.device}
        self.nominal_pos = torch.tensor(config.position, **f32)
        self.nominal_rot = look_at_rotation(
            self.nominal_pos, torch.tensor(config.lookat, **f32), torch.tensor(config.up, **f32)
        )
        self.pos = torch.zeros(num_worlds, 3, **f32)
        self.rot = torch.zeros(num_worlds, 3, 3, **f32)
        self.intrinsics = torch.zeros(num_worlds, 4, **f32)
        self.hfov_deg = torch.zeros(num_worlds, **f32)
        self.reset()

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Resample FOV and pose noise for the worlds in ``mask`` (bool [N]; None = all)."""
        n, cfg, g = self.num_worlds, self.config, self.generator
        f32 = {"dtype": torch.float32, "device": self.device}
        lo, hi = cfg.hfov_deg
        hfov = lo + (hi - lo) * torch.rand(n, generator=g, **f32)
        pos = self.nominal_pos + cfg.pos_std * torch.randn(n, 3, generator=g, **f32)
        noise = _axis_angle_to_matrix(cfg.rot_std * torch.randn(n, 3, generator=g, **f32))
        rot = self.nominal_rot @ noise
        fx = (0.5 * cfg.width) / torch.tan(torch.deg2rad(hfov) * 0.5)
        intr = torch.stack(
            [fx, fx, torch.full_like(fx, 0.5 * cfg.width), torch.full_like(fx, 0.5 * cfg.height)], -1
        )
        if mask is None:
            mask = torch.ones(n, dtype=torch.bool, device=self.device)
        check_world_mask(mask, n)
        self.hfov_deg.copy_(torch.where(mask, hfov, self.hfov_deg))
        self.pos.copy_(torch.where(mask[:, None], pos, self.pos))
        self.rot.copy_(torch.where(mask[:, None, None], rot, self.rot))
        self.intrinsics.copy_(torch.where(mask[:, None], intr, self.intrinsics))

    def fovy_deg(self) -> torch.Tensor:
        """Vertical FOV [N] in degrees (what a MuJoCo camera's ``fovy`` must be)."""
        cfg = self.config
        half = torch.atan(torch.tan(torch.deg2rad(self.hfov_deg) * 0.5) * cfg.height / cfg.width)
        return torch.rad2deg(2.0 * half)


def hfov_to_fx(hfov_deg: float, width: int) -> float:
    """Focal length in pixels for a horizontal FOV spanning ``width`` pixels."""
    return 0.5 * width / math.tan(math.radians(hfov_deg) * 0.5)
