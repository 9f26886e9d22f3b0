"""Where a PPO update spends its time: a torch.profiler breakdown of ``learner.update``.

Builds a stage (as ``train_throughput.py`` does), collects one batch, warms the update up once,
then profiles one more update and writes the top operators by device and by host time, with
the host time per minibatch step. Companion of ``train_throughput.py`` for the update half.

    python benchmarks/profile_update.py --device cuda --num-worlds 16384 --stage teacher
    python benchmarks/profile_update.py --device cpu --num-worlds 4 --minibatch 16   # sanity run
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

from dexhier.benchmarks.common import card_slug, write_profile
from dexhier.benchmarks.train_throughput import add_stage_args, build_stage, parse_stage_args
from dexhier.training import stage_collector


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_stage_args(p, results="profile")
    p.add_argument("--stage", default="teacher", choices=["teacher", "planner"])
    p.add_argument("--rows", type=int, default=25)
    args = parse_stage_args(p)
    _, parts = build_stage(args.stage, args)
    frames = args.num_worlds * args.horizon
    collector = stage_collector(parts, frames_per_batch=frames, total_frames=frames)
    batch = next(iter(collector))
    collector.shutdown(close_env=False)
    cuda = args.device.startswith("cuda")
    parts.learner.update(batch.clone())  # warm-up: allocations, kernels, the buffer
    if cuda:
        torch.cuda.synchronize()
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    with profile(activities=activities) as prof:
        t0 = time.perf_counter()
        parts.learner.update(batch)
        if cuda:
            torch.cuda.synchronize()
        wall = time.perf_counter() - t0
    steps = parts.learner.config.epochs * parts.learner.minibatches_per_epoch
    path = write_profile(prof, Path(args.out) / f"profile_update-{args.stage}-{card_slug(args.device)}.json",
                         benchmark="profile_update", device=args.device, rows=args.rows, stage=args.stage,
                         num_worlds=args.num_worlds, minibatch=args.minibatch, minibatch_steps=steps,
                         update_s=wall, ms_per_minibatch_step=1e3 * wall / steps)
    print(f"update {wall:.3f} s, {steps} minibatch steps, {1e3 * wall / steps:.2f} ms each -> {path}")
    parts.env.close()


if __name__ == "__main__":
    main()
