"""Specs and PPO buffers do not grow with the data they describe (the 16,384-world planner OOM).

TorchRL's ``Unbounded`` keeps full ``[*batch, *shape]`` bounds and every transform holds spec
copies; at 16,384 worlds with depth that exhausted an 80 GB GPU. These tests pin the fix on
the planner stage with depth, the largest env stack: float specs are batched ``Bounded`` boxes
holding one row of bounds, and the PPO buffer keeps only what the loss reads.
"""

from __future__ import annotations

import pytest
import torch
from helpers.stages import typed
from torchrl.data import Bounded

from dexhier.specs import real_box
from dexhier.stages import STAGES
from dexhier.training import stage_collector

pytestmark = pytest.mark.filterwarnings(
    "ignore::UserWarning", "ignore::FutureWarning", "ignore::DeprecationWarning"
)
WORLDS = 4


@pytest.fixture(scope="module")
def planner_parts():
    cfg = typed("train_planner", "preset=smoke", f"env.num_worlds={WORLDS}", "env.depth=true", "logger=none")
    parts = STAGES["train_planner"].build(cfg, torch.device("cpu"))
    parts.frames_per_batch = WORLDS * cfg.horizon  # what the learner was sized for
    yield parts
    parts.env.close()


def _bound_rows(spec) -> list[tuple]:
    """(key, stored bound shape, spec shape) of every leaf with a continuous box."""
    rows = []
    for key, leaf in spec.items(include_nested=True, leaves_only=True):
        low = getattr(leaf.space, "_low", None)
        if low is not None:
            rows.append((key, tuple(low.shape), tuple(leaf.shape)))
    return rows


def test_float_specs_store_one_row_of_bounds(planner_parts):
    env = planner_parts.env
    specs = [
        env.full_observation_spec,
        env.full_state_spec,
        env.full_reward_spec,
        env.full_action_spec,
    ]
    rows = [row for spec in specs for row in _bound_rows(spec)]
    keys = {row[0] for row in rows}
    assert (
        "depth" in keys
        and ("history", "joint_pos") in keys
        and ("history", "depth_embedding") in keys
    )
    for key, stored, shape in rows:
        per_world = torch.Size(shape[1:]).numel()
        # a batched box stores shape[1:]; small non-float specs (flags, counters) may stay full
        assert (
            torch.Size(stored).numel() <= max(per_world, 1)
            or torch.Size(shape).numel() <= 16 * WORLDS
        ), (key, stored, shape)
    assert (
        env.full_observation_spec["depth"].space._low.shape
        == env.full_observation_spec["depth"].shape[1:]
    )


def test_ppo_buffer_holds_only_what_the_loss_reads(planner_parts):
    parts = planner_parts
    collector = stage_collector(parts, frames_per_batch=parts.frames_per_batch, total_frames=parts.frames_per_batch)
    batch = next(iter(collector))
    collector.shutdown(close_env=False)
    assert "depth" in batch.keys()
    parts.learner.update(batch)
    stored = parts.learner.buffer[:]
    assert "depth" not in stored.keys() and "next" not in stored.keys()
    for key in ("advantage", ("plan", "axis"), ("plan", "residual"), ("plan", "axis_log_prob")):
        assert key in stored.keys(include_nested=True), key


def test_real_box_is_batched_and_checks_its_arguments():
    from torchrl.data import Composite

    box = real_box((8, 30, 16))
    assert isinstance(box, Bounded) and box.zero().shape == (8, 30, 16) and box.is_in(box.zero())
    assert Composite(x=box, shape=(8,))["x"].space._low.shape == (30, 16)
    with pytest.raises(TypeError, match="floating"):
        real_box((2,), dtype=torch.int64)
    with pytest.raises(ValueError, match="low < high"):
        real_box((2,), low=1.0, high=1.0)
