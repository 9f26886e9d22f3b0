"""Training throughput: collection + update frames/s beside env-only frames/s, same config.

    python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages teacher planner
    python benchmarks/train_throughput.py --device cpu --num-worlds 4 --minibatch 16 --iterations 2   # smoke

Env-only: the same transformed env stepped as the collector steps it (``step_and_maybe_reset``,
auto-resets included) with zero actions in place of the policy (``env_frames_per_s``, the
issue's reference), and with uniform random actions (``env_moving_frames_per_s``: the fingers
move, as under a policy, so train time minus this is the policy's and the update's own cost).
Train: the stage's ``train`` loop (Collector + learner update) for ``--iterations``. The
planner row runs the full pipeline: student skill (depth when the env renders it), planner,
PPO update. Writes ``benchmarks/results/train_throughput/train_throughput-<card>-<date>.json``.

Several GPUs: ``--nproc 1 2 4 8`` runs the training part once per rank count under torchrun
(``python -m torch.distributed.run --standalone``), every rank with ``--num-worlds`` worlds and
minibatches of ``--minibatch`` (``rank_worlds=each``), and writes one row per (stage, ranks):
train frames/s of all ranks and per rank (GPU), and the scaling efficiency, frames/s per rank
against the one-rank row of the same call (``--nproc`` must then include 1), into
``train_throughput-<card>-<date>-ranks.json``:

    python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --nproc 1 2 4 8
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from torchrl.envs.utils import set_exploration_type

from dexhier import distributed
from dexhier.benchmarks.common import REPO, print_table, results_dir, time_per_call, write_result
from dexhier.stages import STAGES as STAGE_SCRIPTS
from dexhier.stages.runner import quiet_warp
from dexhier.stages.skills import AUTOCAST_DTYPES
from dexhier.training import train
from dexhier.training.trainer import exploration_type

STAGES = {"teacher": STAGE_SCRIPTS["train_skill_teacher"], "planner": STAGE_SCRIPTS["train_planner"]}
CONFIGS = REPO / "experiments" / "configs"


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def env_frames_per_s(env, steps: int, *, moving: bool = False) -> float:
    """The transformed env stepped as the collector steps it (``step_and_maybe_reset``, so
    finished episodes are reset), with zero actions instead of a policy; with ``moving``,
    uniform actions in [-1, 1], so the fingers move as under a policy (the contacts and the
    solver's work differ from a held grasp, and that is part of what a policy's rollout costs)."""
    td = env.reset()
    action = torch.zeros(*env.batch_size, 16, device=env.device)
    gen = torch.Generator(device=env.device).manual_seed(0)

    def step(td):
        if moving:
            action.uniform_(-1.0, 1.0, generator=gen)
        return env.step_and_maybe_reset(td.set("action", action))[1]

    for _ in range(2):
        td = step(td)
    _sync(env.device)
    t0 = time.perf_counter()
    for _ in range(steps):
        td = step(td)
    _sync(env.device)
    return steps * env.batch_size[0] / (time.perf_counter() - t0)


@contextmanager
def collector_mode(exploration: str = "random"):
    """As the Collector runs the policy: without autograd, with the loop's exploration type."""
    with torch.no_grad(), set_exploration_type(exploration_type(exploration)):
        yield


def policy_forward_s(parts, *, steps: int) -> float:
    """Seconds per rollout-policy call on a freshly reset batch, in :func:`collector_mode`."""
    td = parts.env.reset()
    with collector_mode():
        return time_per_call(lambda: parts.policy(td.clone(False)), device=str(parts.env.device),
                             warmup=2, iters=steps)


def add_stage_args(p: argparse.ArgumentParser, *, results: str = "train_throughput") -> None:
    """The options every stage benchmark shares: device, preset, sizes, depth, output folder."""
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--preset", default=None, help="config preset (default: full on cuda, smoke on cpu)")
    p.add_argument("--num-worlds", type=int, default=16384)
    p.add_argument("--horizon", type=int, default=8)
    p.add_argument("--minibatch", type=int, default=32768)
    p.add_argument("--depth", action="store_true", help="env.depth=true (needs the env's depth option)")
    p.add_argument("--ppo-cuda-graph", action=argparse.BooleanOptionalAction, default=None,
                   help="graphed PPO minibatch steps on or off (default: the preset's ppo.cuda_graph)")
    p.add_argument("--skill-autocast", choices=[*sorted(AUTOCAST_DTYPES), "none"], default=None,
                   help="planner: skill.autocast, the frozen skill in that precision; none = float32 "
                        "(default: the config's; the full preset uses bf16)")
    p.add_argument("--tf32", action=argparse.BooleanOptionalAction, default=None,
                   help="float32_matmul_precision=high (TF32 tensor cores) or highest "
                        "(default: the config's; the full presets use high)")
    p.add_argument("--group-candidates", action=argparse.BooleanOptionalAction, default=None,
                   help="env.scene.group_candidates: MuJoCo Warp's narrow phase on type-sorted candidates "
                        "(default: the config's, on for CUDA)")
    p.add_argument("--override", action="append", default=[], metavar="KEY=VALUE",
                   help="an extra hydra override of the stage config (repeatable), e.g. "
                        "env.scene.multiccd=false; recorded in the result row")
    p.add_argument("--out", default=str(results_dir(results)))


def parse_stage_args(p: argparse.ArgumentParser) -> argparse.Namespace:
    args = p.parse_args()
    args.preset = args.preset or ("full" if args.device.startswith("cuda") else "smoke")
    if args.skill_autocast and "planner" not in (getattr(args, "stages", None) or [getattr(args, "stage", None)]):
        p.error("--skill-autocast applies to the planner stage (the only one with a frozen skill)")
    return args


def stage_config(stage: str, args):
    """The stage's typed config with the benchmark's sizes (an untrained skill for the planner)."""
    overrides = [f"preset={args.preset}", f"device={args.device}", f"env.num_worlds={args.num_worlds}",
                 f"horizon={args.horizon}", f"ppo.minibatch_size={args.minibatch}", "logger=none", "progress=false",
                 f"env.depth={str(args.depth).lower()}"]  # fmt: skip
    if args.group_candidates is not None:
        overrides.append(f"env.scene.group_candidates={str(args.group_candidates).lower()}")
    overrides += args.override
    if args.tf32 is not None:
        overrides.append(f"float32_matmul_precision={'high' if args.tf32 else 'highest'}")
    if args.ppo_cuda_graph is not None:
        overrides.append(f"ppo.cuda_graph={str(args.ppo_cuda_graph).lower()}")
    if stage == "planner":
        overrides += ["skill.checkpoint=null", "skill.allow_untrained=true"]
        if args.skill_autocast:
            value = "null" if args.skill_autocast == "none" else args.skill_autocast
            overrides.append(f"skill.autocast={value}")
    with initialize_config_dir(config_dir=str(CONFIGS / STAGES[stage].name), version_base="1.3"):
        return STAGES[stage].config_from(compose("config", overrides=overrides))


def build_stage(stage: str, args):
    """``(config, StageParts)`` of ``stage`` ("teacher" or "planner") at the benchmark's sizes."""
    quiet_warp()
    cfg = stage_config(stage, args)
    torch.set_float32_matmul_precision(cfg.float32_matmul_precision)  # process-wide, as run_stage sets it
    return cfg, STAGES[stage].build(cfg, torch.device(args.device))


def measure(stage: str, args) -> dict:
    cfg, parts = build_stage(stage, args)
    fpb = args.num_worlds * args.horizon
    env_fps = env_frames_per_s(parts.env, steps=args.env_steps)
    env_moving_fps = env_frames_per_s(parts.env, steps=args.env_steps, moving=True)
    policy_ms = 1e3 * policy_forward_s(parts, steps=args.env_steps)
    with tempfile.TemporaryDirectory() as tmp:
        loop = dataclasses.replace(cfg, out_dir=tmp, total_frames=fpb * (args.iterations + 1),
                                   checkpoint_every=args.iterations + 1)  # fmt: skip
        result = train(parts, loop)  # the first iteration is warm-up (compilation, buffers)
    first, last = result.curve[0], result.curve[-1]  # time after the warm-up iteration only
    train_fps = (last["frames"] - first["frames"]) / max(last["time_s"] - first["time_s"], 1e-9)
    grouped = parts.env.base_env.sim.group_candidates  # the in-hand env under the stage's transform stack
    parts.env.close()
    timed = result.curve[1:] or result.curve  # logged iterations after the warm-up one
    return {"stage": stage, "num_worlds": args.num_worlds, "ppo_cuda_graph": bool(cfg.ppo.cuda_graph),
            "skill_autocast": cfg.skill.autocast if hasattr(cfg, "skill") else None,
            "tf32": torch.get_float32_matmul_precision() != "highest",
            "group_candidates": grouped, "overrides": list(args.override),
            "train_frames_per_s": train_fps,
            "env_frames_per_s": env_fps, "ratio": train_fps / env_fps,
            # the same with random actions: separates the physics of a moving hand from the policy's cost
            "env_moving_frames_per_s": env_moving_fps,
            "policy_forward_ms": policy_ms,  # one rollout-policy call for all worlds, no autograd
            # where an iteration's time goes: collection (policy + env) and the learner's update
            "collect_s": statistics.median(r["collect_s"] for r in timed),
            "update_s": statistics.median(r["update_s"] for r in timed)}


def measure_rank(stage: str, args) -> dict:
    """The training loop of ``stage`` on this rank of a torchrun job (every rank with
    ``args.num_worlds`` worlds); frames/s of all ranks, from rank 0's clock."""
    cfg = stage_config(stage, args)
    torch.set_float32_matmul_precision(cfg.float32_matmul_precision)
    parts = STAGES[stage].build(cfg, distributed.init(args.device, timeout_minutes=cfg.dist_timeout_minutes))
    ranks = distributed.world_size()
    frames = args.num_worlds * args.horizon * ranks
    with tempfile.TemporaryDirectory() as tmp:
        loop = dataclasses.replace(cfg, out_dir=tmp, total_frames=frames * (args.iterations + 1),
                                   checkpoint_every=args.iterations + 1)  # fmt: skip
        result = train(parts, loop)  # the first iteration is warm-up (compilation, buffers)
    parts.env.close()
    first, last = result.curve[0], result.curve[-1]
    fps = (last["frames"] - first["frames"]) / max(last["time_s"] - first["time_s"], 1e-9)
    timed = result.curve[1:] or result.curve
    return {"stage": stage, "ranks": ranks, "num_worlds_per_rank": args.num_worlds,
            "ppo_cuda_graph": bool(cfg.ppo.cuda_graph), "overrides": list(args.override),
            "train_frames_per_s": fps, "train_frames_per_s_per_rank": fps / ranks,
            "collect_s": statistics.median(r["collect_s"] for r in timed),
            "update_s": statistics.median(r["update_s"] for r in timed)}  # fmt: skip


def without_option(argv: list[str], option: str) -> list[str]:
    """``argv`` without ``option`` and the values that follow it."""
    out, skipping = [], False
    for token in argv:
        if token == option or token.startswith(option + "="):
            skipping = token == option
            continue
        if skipping and not token.startswith("--"):
            continue
        skipping = False
        out.append(token)
    return out


def scaling_rows(args, argv: list[str]) -> list[dict]:
    """One torchrun job per rank count of ``args.nproc``; its rows with the scaling efficiency."""
    if 1 not in args.nproc:
        raise SystemExit("--nproc must include 1: the scaling efficiency is per rank against one rank")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sorted(set(args.nproc)):
            out = Path(tmp) / f"rows-{n}.json"
            cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", str(n), "-m",
                   __name__, *without_option(argv, "--nproc"), "--rank-rows", str(out)]  # fmt: skip
            subprocess.run(cmd, check=True, cwd=REPO)
            rows += json.loads(out.read_text())
    single = {r["stage"]: r["train_frames_per_s"] for r in rows if r["ranks"] == 1}
    for r in rows:
        r["scaling_efficiency"] = r["train_frames_per_s_per_rank"] / single[r["stage"]]
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_stage_args(p)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--env-steps", type=int, default=50)
    p.add_argument("--stages", nargs="+", default=list(STAGES), choices=list(STAGES))
    p.add_argument("--nproc", type=int, nargs="+", default=None,
                   help="rank counts (torchrun, one device each): rows per (stage, ranks) with the scaling "
                        "efficiency against 1 rank, which must be among them")  # fmt: skip
    p.add_argument("--rank-rows", default=None, help=argparse.SUPPRESS)  # a torchrun worker of --nproc: its rows
    args = parse_stage_args(p)
    quiet_warp()
    if args.rank_rows:
        rows = [measure_rank(stage, args) for stage in args.stages]
        if distributed.is_main():
            Path(args.rank_rows).write_text(json.dumps(rows))
        distributed.teardown()
        return
    if args.nproc:
        rows = scaling_rows(args, sys.argv[1:])
        print_table(rows)
        print(write_result("train_throughput", args.device, rows, args.out, tag="ranks"))
        return
    rows = [measure(stage, args) for stage in args.stages]
    print_table(rows)
    print(write_result("train_throughput", args.device, rows, args.out))


if __name__ == "__main__":
    main()
