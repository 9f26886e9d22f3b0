"""Per-batch training statistics from collected data ``[N, T]`` (all 0-d tensors, no sync).

Reads ``("next", "reward")``, ``("next", "done")``, ``("next", "success")`` and
``("next", "goal_reached")`` (if present), every
``("next", "info", k)`` entry, and the ``RewardSum``/``StepCounter`` outputs
``("next", "episode_reward")`` / ``("next", "step_count")`` of finished episodes.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    values = values.reshape(mask.shape).to(torch.float32)
    count = mask.sum()
    return torch.where(count > 0, (values * mask).sum() / count.clamp_min(1), torch.full_like(count, float("nan"), dtype=torch.float32))


def batch_metrics(batch: TensorDictBase) -> dict[str, torch.Tensor]:
    """Mean reward, per-term ``info`` means, success rate, sim faults and finished episodes.

    Returns keys ``reward``, ``info/<k>`` (mean per step; ``sim_faults`` is a count),
    ``success`` (share of steps at the goal), ``episodes`` (finished in this batch), and means
    over the finished episodes (NaN when none finished): ``episode_reward``, ``episode_length``
    and ``episode_success`` (share that reached the goal at some step: the paper's success rate,
    the reorientation env's ``goal_reached``).
    """
    nxt = batch.get("next")
    out = {"reward": nxt.get("reward").float().mean()}
    if "info" in nxt.keys():
        for key, value in nxt.get("info").items(include_nested=True, leaves_only=True):
            name = "/".join(key) if isinstance(key, tuple) else key
            out[f"info/{name}"] = value.float().sum() if name == "sim_faults" else value.float().mean()
    if "success" in nxt.keys():
        out["success"] = nxt.get("success").float().mean()
    done = nxt.get("done").reshape(batch.shape)
    out["episodes"] = done.sum()
    if "episode_reward" in nxt.keys():
        out["episode_reward"] = _masked_mean(nxt.get("episode_reward"), done)
    if "goal_reached" in nxt.keys():
        out["episode_success"] = _masked_mean(nxt.get("goal_reached"), done)
    if "step_count" in nxt.keys():
        out["episode_length"] = _masked_mean(nxt.get("step_count"), done)
    return out
