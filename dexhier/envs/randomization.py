"""Per-world domain randomization (HORA's ranges) and random object pushes.

Everything is written into the batched MuJoCo Warp model fields through the sim's torch views,
with ``torch.where`` on a reset mask, so it runs inside the captured control step and only the
reset worlds change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from dexhier.envs.sim import BatchedSim


def _check_range(name: str, r: tuple[float, float], lo: float = -math.inf) -> None:
    if len(r) != 2 or not r[0] <= r[1] or r[0] < lo:
        raise ValueError(f"RandomizationConfig.{name} must be (low, high) with {lo} <= low <= high, got {r}")


@dataclass(frozen=True)
class RandomizationConfig:
    """Ranges re-drawn for a world at each of its resets (uniform unless said otherwise).

    Args:
        enabled: draw at all (False keeps the nominal model: tests, parity checks).
        mass: object mass (kg); the inertia scales with it.
        com_offset: ± offset of the object's centre of mass per axis (m).
        friction: sliding friction of the object and the hand (MuJoCo takes the max of a pair,
            so both get the draw).
        kp / kd: per-joint PD gains.
        push_prob: probability per control step of a new random push on the object.
        push_scale: push force = N(0, 1) * push_scale * mass (N), per axis.
        push_decay: the push force decays by this factor every ``push_decay_interval`` s.
    """

    enabled: bool = True
    mass: tuple[float, float] = (0.01, 0.25)
    com_offset: float = 0.01
    friction: tuple[float, float] = (0.3, 3.0)
    kp: tuple[float, float] = (2.9, 3.1)
    kd: tuple[float, float] = (0.09, 0.11)
    push_prob: float = 0.25
    push_scale: float = 2.0
    push_decay: float = 0.9
    push_decay_interval: float = 0.08

    def __post_init__(self) -> None:
        _check_range("mass", self.mass, lo=1e-4)
        _check_range("friction", self.friction, lo=0.0)
        _check_range("kp", self.kp, lo=0.0)
        _check_range("kd", self.kd, lo=0.0)
        if self.com_offset < 0:
            raise ValueError(f"RandomizationConfig.com_offset must be >= 0, got {self.com_offset}")
        if not 0.0 <= self.push_prob <= 1.0:
            raise ValueError(f"RandomizationConfig.push_prob must be in [0, 1], got {self.push_prob}")
        if not 0.0 < self.push_decay <= 1.0 or self.push_decay_interval <= 0:
            raise ValueError("RandomizationConfig.push_decay must be in (0, 1] and push_decay_interval > 0")


def _uniform(r: tuple[float, float], shape, gen: torch.Generator, device) -> torch.Tensor:
    return r[0] + (r[1] - r[0]) * torch.rand(shape, generator=gen, device=device)


class DomainRandomizer:
    """Draws physics parameters for reset worlds and applies random pushes.

    Args:
        sim: the batched simulation whose model views are written.
        config: the ranges.
        control_dt: seconds per control step (for the push decay).

    Attributes:
        priv: ``[num_worlds, 5]`` the drawn (mass, friction, com x, y, z) per world, kept for
            the teacher's privileged information.
    """

    def __init__(self, sim: BatchedSim, config: RandomizationConfig, *, control_dt: float) -> None:
        self.sim, self.config = sim, config
        n, dev = sim.config.num_worlds, sim.torch_device
        self.priv = torch.zeros(n, 5, device=dev)
        self.push_force = torch.zeros(n, 3, device=dev)
        self._decay = config.push_decay ** (control_dt / config.push_decay_interval)
        self._write_priv_nominal()

    def _write_priv_nominal(self) -> None:
        s, nom = self.sim.scene, self.sim.nominal
        self.priv[:, 0] = nom["body_mass"][:, s.object_body]
        self.priv[:, 1] = nom["geom_friction"][:, s.object_geom, 0]
        self.priv[:, 2:5] = 0.0

    def randomize(self, mask: torch.Tensor, gen: torch.Generator) -> None:
        """Re-draws every parameter for the worlds in ``mask`` (``[num_worlds]`` bool)."""
        cfg, sim = self.config, self.sim
        s, m, nom = sim.scene, sim.model, sim.nominal
        n, dev = sim.config.num_worlds, sim.torch_device
        if not cfg.enabled:
            return
        b = s.object_body
        mass = _uniform(cfg.mass, (n,), gen, dev)
        com = _uniform((-cfg.com_offset, cfg.com_offset), (n, 3), gen, dev)
        friction = _uniform(cfg.friction, (n,), gen, dev)
        kp = _uniform(cfg.kp, (n, 16), gen, dev)
        kd = _uniform(cfg.kd, (n, 16), gen, dev)
        mk = mask[:, None]
        m.body_mass[:, b] = torch.where(mask, mass, m.body_mass[:, b])
        ratio = (mass / nom["body_mass"][:, b])[:, None]
        m.body_inertia[:, b] = torch.where(mk, nom["body_inertia"][:, b] * ratio, m.body_inertia[:, b])
        m.body_ipos[:, b] = torch.where(mk, nom["body_ipos"][:, b] + com, m.body_ipos[:, b])
        fr = m.geom_friction[:, :, 0]
        fr.copy_(torch.where(mk, friction[:, None].expand_as(fr), fr))
        gain, bias = m.actuator_gainprm, m.actuator_biasprm
        gain[:, :, 0] = torch.where(mk, kp, gain[:, :, 0])
        bias[:, :, 1] = torch.where(mk, -kp, bias[:, :, 1])
        bias[:, :, 2] = torch.where(mk, -kd, bias[:, :, 2])
        sim.refresh_object_constants(mask)
        drawn = torch.cat([mass[:, None], friction[:, None], com], dim=-1)
        self.priv.copy_(torch.where(mk, drawn, self.priv))
        self.push_force.masked_fill_(mk, 0.0)

    def push(self, gen: torch.Generator) -> None:
        """Decays the current pushes, starts new ones, writes them to ``xfrc_applied``."""
        cfg, sim = self.config, self.sim
        if not cfg.enabled or cfg.push_prob == 0.0:
            return
        n, dev = sim.config.num_worlds, sim.torch_device
        b = sim.scene.object_body
        fresh = torch.rand(n, generator=gen, device=dev) < cfg.push_prob
        force = torch.randn(n, 3, generator=gen, device=dev) * cfg.push_scale * sim.model.body_mass[:, b:b + 1]
        self.push_force.copy_(torch.where(fresh[:, None], force, self.push_force * self._decay))
        sim.data.xfrc_applied[:, b, :3] = self.push_force
