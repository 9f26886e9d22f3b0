"""A PPO learner on synthetic data, and the check that its minibatch step reads nothing back."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torch.overrides import TorchFunctionMode

from dexhier.modules.skill_policy import make_skill_ppo_actor
from dexhier.objectives import PPOConfig, PPOLearner


def learner_and_minibatch(device: str, batch: int = 4096, **config):
    """A PPO learner with the default loss options (or ``config`` overrides) and one synthetic
    minibatch on ``device``."""
    from torchrl.modules import ValueOperator

    net = nn.Sequential(nn.Linear(8, 64), nn.ELU(), nn.Linear(64, 4)).to(device)
    actor = make_skill_ppo_actor(TensorDictModule(net, in_keys=["obs"], out_keys=[("skill", "action")]),
                                 action_dim=4, init_std=0.5).to(device)
    critic = ValueOperator(nn.Sequential(nn.Linear(8, 64), nn.ELU(), nn.Linear(64, 1)), in_keys=["obs"]).to(device)
    cfg = PPOConfig(**{"minibatch_size": batch, **config})  # defaults: clipped value loss, adaptive KL, value norm
    learner = PPOLearner(actor, critic, config=cfg, frames_per_batch=batch, device=device)
    mb = TensorDict({"obs": torch.randn(batch, 8, device=device)}, batch_size=[batch], device=device)
    with torch.no_grad():
        actor(mb)
    for key in learner.buffer_keys:
        if key not in mb.keys(True):
            mb.set(key, torch.randn(batch, 1, device=device))
    return learner, mb


def collected_batch(mb: TensorDict, *, reward: torch.Tensor, next_obs: torch.Tensor | None = None) -> TensorDict:
    """The 64 rows of ``mb`` as a collected batch [8 worlds, 8 steps] with no episode end, on
    ``mb``'s device (``next_obs`` [8, 8, 8]: random unless given)."""
    device = mb.device
    batch = TensorDict({k: mb.get(k) for k in mb.keys(True, True)}, [64], device=device).reshape(8, 8)
    batch.set(("next", "done"), torch.zeros(8, 8, 1, dtype=torch.bool, device=device))
    batch.set(("next", "terminated"), torch.zeros(8, 8, 1, dtype=torch.bool, device=device))
    batch.set(("next", "reward"), reward.to(device))
    batch.set(("next", "obs"), torch.randn(8, 8, 8, device=device) if next_obs is None else next_obs)
    return batch


class HostToMetaCopies(TorchFunctionMode):
    """Records every call that puts host data on the meta device (``torch.tensor(x,
    device=...)``, ``cpu_tensor.to(...)``, ``copy_`` from the CPU): on CUDA each is a
    host-to-device transfer, which a captured CUDA graph cannot replay. (Arithmetic with 0-d
    CPU tensors passes: CUDA takes those as kernel arguments.)"""

    _CREATE = (torch.tensor, torch.as_tensor, torch.asarray)

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[str] = []

    def __torch_function__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        to_meta = isinstance(out, torch.Tensor) and out.is_meta
        cpu_in = any(isinstance(a, torch.Tensor) and a.device.type == "cpu" for a in args)
        moves = getattr(func, "__name__", "") in ("to", "copy_", "cuda", "_to_copy")
        if to_meta and (func in self._CREATE or (cpu_in and moves)):
            self.calls.append(getattr(func, "__qualname__", str(func)))
        return out


def step_on_meta(learner: PPOLearner, mb) -> dict:
    """Minibatch steps with the learner, its optimizer state and ``mb`` on meta tensors
    (shapes, no data), where every host read of a tensor value raises, as a device sync
    would stall the host on CUDA (and break a CUDA graph capture). The second meta step, once
    per-device caches are warm, must also copy nothing from the host."""
    learner.minibatch_step(mb)  # creates the optimizer state
    meta = torch.device("meta")
    learner.loss.to(meta)
    for state in learner.optimizer.state.values():
        for k, v in list(state.items()):
            if torch.is_tensor(v) and k != "step":  # Adam keeps its step count on the host here
                state[k] = v.to(meta)
    learner.schedule.lr = learner.schedule.lr.to(meta)
    for group in learner.optimizer.param_groups:
        group["lr"] = learner.schedule.lr.clone()
    mb = mb.to(meta)
    learner.minibatch_step(mb)
    with HostToMetaCopies() as copies:
        row = learner.minibatch_step(mb)
    assert not copies.calls, f"host-to-device copies in the step: {copies.calls}"
    return row


def step_without_sync(learner, mb) -> dict:
    """One minibatch step after a warm-up one, under sync-debug "error" (a sync raises)."""
    learner.minibatch_step(mb.clone())  # warm-up: optimizer state, cuBLAS handles
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        return learner.minibatch_step(mb.clone())
    finally:
        torch.cuda.set_sync_debug_mode("default")
