"""Energy and smoothness figures of the hand, averaged over the substeps of a control step.

Definitions (per world, per control step; the paper's smoothness table reports their episode
means, Work and LinVel ×10):

- ``torque``:   mean over joints of |τ| (N·m)
- ``work``:     mean over joints of |τ · q̇| · dt_control (J), the mechanical work per step
- ``dof_acc``:  mean over joints of |q̈| (rad/s²)
- ``dof_vel``:  mean over joints of |q̇| (rad/s)
- ``lin_vel``:  ‖v_object‖ (m/s)

Plus the two quantities HORA's reward penalises, from the same substeps:
``torque_sq`` = ‖τ‖² and ``power_sq`` = (τ · q̇)².
"""

from __future__ import annotations

import torch

from dexhier.envs.sim import BatchedSim

METRIC_NAMES = ("torque", "work", "dof_acc", "dof_vel", "lin_vel", "torque_sq", "power_sq")


class SubstepMetrics:
    """Accumulates ``METRIC_NAMES`` over substeps into preallocated buffers.

    Args:
        sim: the simulation whose views are read (hand joints are qpos/qvel 0..15).
        control_dt: seconds per control step.

    Attributes:
        values: ``[num_worlds, len(METRIC_NAMES)]``, valid after ``finish()``.
    """

    def __init__(self, sim: BatchedSim, *, control_dt: float) -> None:
        self.sim = sim
        self.control_dt = control_dt
        self.values = torch.zeros(sim.config.num_worlds, len(METRIC_NAMES), device=sim.torch_device)
        self._sum = torch.zeros_like(self.values)

    def begin(self) -> None:
        self._sum.zero_()

    def accumulate(self) -> None:
        d, a = self.sim.data, self.sim.scene.object_dof
        tau = d.actuator_force
        qvel = d.qvel[:, :16]
        qacc = d.qacc[:, :16]
        power = (tau * qvel).sum(-1)
        terms = torch.stack(
            [
                tau.abs().mean(-1),
                (tau * qvel).abs().mean(-1) * self.control_dt,
                qacc.abs().mean(-1),
                qvel.abs().mean(-1),
                d.qvel[:, a:a + 3].norm(dim=-1),
                (tau * tau).sum(-1),
                power * power,
            ],
            dim=-1,
        )
        self._sum.add_(terms)

    def finish(self) -> None:
        self.values.copy_(self._sum / self.sim.config.substeps)

    def as_dict(self) -> dict[str, torch.Tensor]:
        return {name: self.values[:, i] for i, name in enumerate(METRIC_NAMES)}
