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

:func:`penalty_terms` weighs HORA's four penalties for a task's reward (the rotation skill's,
and the reorientation env's where its weights are set): one definition for both envs.
"""

from __future__ import annotations

import torch

from dexhier.envs.sim import BatchedSim

METRIC_NAMES = ("torque", "work", "dof_acc", "dof_vel", "lin_vel", "torque_sq", "power_sq")
# HORA's penalty terms (reported under ("info", name)) and the config fields that weigh them.
PENALTY_TERMS = ("linvel_penalty", "pose_penalty", "torque_penalty", "work_penalty")
PENALTY_WEIGHTS = ("w_linvel", "w_pose", "w_torque", "w_work")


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


def penalty_terms(config, sim: BatchedSim, metrics: SubstepMetrics, init_joint_pos: torch.Tensor) -> list[torch.Tensor]:
    """HORA's penalties, weighted and negated, in :data:`PENALTY_TERMS` order (``[N]`` each):

        −w_linvel‖v_obj‖₁, −w_pose‖q − q_init‖², −w_torque‖τ‖², −w_work(τ·q̇)²

    ``config`` carries the :data:`PENALTY_WEIGHTS` fields; ``metrics`` has finished this step
    (its τ terms are substep means); ``init_joint_pos`` ``[N, 16]`` is the episode's start pose.
    """
    w_linvel, w_pose, w_torque, w_work = (getattr(config, name) for name in PENALTY_WEIGHTS)
    lin, _ = sim.object_velocity()
    m = metrics.as_dict()
    q = sim.data.qpos[:, :16]
    return [-w_linvel * lin.abs().sum(-1), -w_pose * ((q - init_joint_pos) ** 2).sum(-1),
            -w_torque * m["torque_sq"], -w_work * m["power_sq"]]
