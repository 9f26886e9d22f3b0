"""Where the training loop makes the host wait for the GPU: a count of host syncs by call site.

Builds a stage as ``train_throughput.py`` does, warms it up, then collects one batch with the
stage's own Collector (``horizon`` steps of policy, env and collector bookkeeping) and runs
one PPO update under ``torch.cuda.set_sync_debug_mode("warn")``. Every synchronizing CUDA call is
traced to the innermost frames outside torch itself, and counted per step (collection) or per
update. A sync stalls the host until the GPU drains, so a host-bound loop pays for each one.
Two timing rows follow (``ms``, over ``--steps`` calls, without autograd as the Collector runs):
the policy forward alone and a collection step (policy + ``step_and_maybe_reset``).

    python benchmarks/sync_audit.py --device cuda --num-worlds 16384 --stage planner --depth
    python benchmarks/sync_audit.py --device cpu --num-worlds 4 --steps 2   # sanity run (no syncs on the CPU)
"""

from __future__ import annotations

import argparse
import traceback
import warnings
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import torch

from dexhier.benchmarks.common import REPO, print_table, time_per_call, write_result
from dexhier.benchmarks.train_throughput import (
    add_stage_args,
    build_stage,
    collector_mode,
    parse_stage_args,
    policy_forward_s,
)
from dexhier.training import stage_collector

_TORCH_DIR = str(Path(torch.__file__).parent)


def call_site(stack: list[traceback.FrameSummary], depth: int = 3) -> str:
    """The ``depth`` innermost frames of ``stack`` outside torch and the warnings machinery."""
    frames = [f for f in reversed(stack) if not f.filename.startswith(_TORCH_DIR)
              and not f.filename.endswith(("warnings.py", __file__))]  # fmt: skip
    return " < ".join(f"{_short(f.filename)}:{f.lineno} ({f.name})" for f in frames[:depth])


def _short(path: str) -> str:
    for marker in ("site-packages/", str(REPO) + "/"):
        if marker in path:
            return path.split(marker, 1)[1]
    return path


@contextmanager
def count_syncs(device: torch.device, *, frames: int = 3):
    """Counts synchronizing CUDA calls by :func:`call_site` (``frames`` deep; a no-op counter
    on the CPU)."""
    counts: Counter = Counter()
    if device.type != "cuda":
        yield counts
        return

    def record(message, category, filename, lineno, file=None, line=None):
        if "synchroniz" in str(message):
            counts[call_site(traceback.extract_stack()[:-1], frames)] += 1

    with warnings.catch_warnings():  # restores showwarning and the filters on exit
        warnings.simplefilter("always")
        warnings.showwarning = record
        torch.cuda.set_sync_debug_mode("warn")
        try:
            yield counts
        finally:
            torch.cuda.synchronize(device)
            torch.cuda.set_sync_debug_mode("default")


def rows_of(phase: str, counts: Counter, per: int) -> list[dict]:
    total = {"phase": phase, "site": "(all)", "syncs": sum(counts.values()) / per, "ms": None}
    return [total] + [{"phase": phase, "site": s, "syncs": n / per, "ms": None} for s, n in counts.most_common()]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_stage_args(p, results="sync_audit")
    p.add_argument("--stage", default="planner", choices=["teacher", "planner"])
    p.add_argument("--steps", type=int, default=20, help="calls per timing row")
    p.add_argument("--frames", type=int, default=3, help="stack frames that name a call site")
    args = parse_stage_args(p)
    _, parts = build_stage(args.stage, args)
    env, policy, device = parts.env, parts.policy, torch.device(args.device)
    frames_per_batch = args.num_worlds * args.horizon
    batches = iter(stage_collector(parts, frames_per_batch=frames_per_batch, total_frames=2 * frames_per_batch))
    batch = next(batches)  # warm-up: compilation, graphs, buffers
    parts.learner.update(batch.clone())
    with count_syncs(device, frames=args.frames) as collect:  # one batch: horizon steps of policy, env, collector
        batch = next(batches)
    with count_syncs(device, frames=args.frames) as update:
        parts.learner.update(batch)
    rows = rows_of("collect_step", collect, args.horizon) + rows_of("update", update, 1)
    rows.append({"phase": "timing", "site": "policy_forward", "syncs": None,
                 "ms": 1e3 * policy_forward_s(parts, steps=args.steps)})
    state = {"td": env.reset()}

    def collect_step() -> None:
        _, state["td"] = env.step_and_maybe_reset(policy(state["td"]))

    with collector_mode():
        ms = 1e3 * time_per_call(collect_step, device=args.device, warmup=2, iters=args.steps)
    rows.append({"phase": "timing", "site": "collect_step", "syncs": None, "ms": ms})
    print_table(rows)
    print(write_result("sync_audit", args.device, rows, args.out, tag=args.stage))
    env.close()


if __name__ == "__main__":
    main()
