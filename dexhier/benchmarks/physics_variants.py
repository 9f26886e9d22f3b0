"""Narrow-phase settings against speed and grasp quality, each measured in one run.

For every variant (a set of ``SceneConfig`` collision switches) at one world count: the env's
control steps/s (TorchRL ``step_and_maybe_reset``), raw physics from the env's grasps with
moving targets (as ``env_throughput.py``), the contacts per world, and the share of a sample
of the shipped grasps that still holds its object for 2 s with held targets. A switch that
buys speed by dropping grasps shows it in the same row. Writes
``benchmarks/results/physics_variants/physics_variants-<card>-<date>.json``.

    python benchmarks/physics_variants.py --device cuda --worlds 16384
    python benchmarks/physics_variants.py --device cuda --worlds 16384 --variants default hull_round_objects
    python benchmarks/physics_variants.py --device cpu --worlds 8 --quick --variants default box_box_convex
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import torch

from dexhier.benchmarks.common import print_table, results_dir, write_result
from dexhier.benchmarks.env_throughput import bench_env, bench_raw
from dexhier.envs import InHandConfig, RotationConfig, RotationEnv, SceneConfig
from dexhier.envs.allegro import HandConfig
from dexhier.envs.grasp_cache import DEFAULT_CACHE, GraspCache
from dexhier.envs.grasps import validate_grasps

# name -> SceneConfig overrides ("self_collision" goes to the hand; "nconmax" / "njmax", the
# per-world contact and constraint capacity, to the env).
ENV_KEYS = ("nconmax", "njmax")
VARIANTS: dict[str, dict] = {
    "default": {},
    "box_box_convex": {"box_box_primitive": False},  # MuJoCo Warp's own default
    "ccd_tol_1e-4": {"ccd_tolerance": 1e-4},
    "ccd_iter_12": {"ccd_iterations": 12},
    "no_multiccd": {"multiccd": False},
    "no_self_collision": {"self_collision": False},
    "no_multiccd_no_self_collision": {"multiccd": False, "self_collision": False},
    "hull_32": {"hull_vertices": 32},  # coarser object hulls: cheaper GJK/EPA and face clipping
    "hull_round_objects": {"round_primitives": False},  # cylinders and balls as hulls, not primitives
    "grouped_candidates": {"group_candidates": True},  # same contacts, type-sorted narrow phase
    "ungrouped_candidates": {"group_candidates": False},  # the narrow phase as MuJoCo Warp orders it
    "njmax_128": {"njmax": 128, "nconmax": 28},
    "tol_iter": {"ccd_tolerance": 1e-4, "ccd_iterations": 12},
    "tol_iter_no_multiccd": {"ccd_tolerance": 1e-4, "ccd_iterations": 12, "multiccd": False},
    # elliptic friction cones, friction rows 10x stiffer than the normal: less creep in a grasp
    "elliptic_impratio_10": {"cone": "elliptic", "impratio": 10.0},
}


def scene_for(overrides: dict) -> SceneConfig:
    o = {k: v for k, v in overrides.items() if k not in ENV_KEYS}
    hand = HandConfig(self_collision=o.pop("self_collision", True))
    return replace(SceneConfig(), hand=hand, **o)


def hold_rate(scene: SceneConfig, *, sample: int, device: str, batch: int, cache_path: str | Path = DEFAULT_CACHE
              ) -> float:
    """Share of the first ``sample`` grasps per variant of a cache (the shipped one by default)
    that hold for 40 control steps. A cache holds the grasps that held under the physics it was
    validated with, so that physics' row reads high: compare switches on caches of both."""
    cache = GraspCache.load(cache_path).first(sample)  # validation reads only the scene's variants
    env = InHandConfig()
    kept = validate_grasps(cache, scene, hold_steps=40, drop_height=env.drop_height, batch=batch, device=device,
                           progress=False)
    v = kept.settings["validated"]
    return v["kept"] / v["of"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--worlds", type=int, default=16384)
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--hold-sample", type=int, default=None,
                   help="grasps per object variant in the hold check (default 400 on CUDA, 4 on the CPU)")
    p.add_argument("--hold-cache", default=str(DEFAULT_CACHE),
                   help="grasp cache of the hold check (default: the shipped one)")
    p.add_argument("--quick", action="store_true", help="few iterations (sanity run)")
    p.add_argument("--tag", default="")
    p.add_argument("--out", default=str(results_dir("physics_variants")))
    args = p.parse_args()
    cuda = args.device.startswith("cuda")
    warmup, iters = (1, 2) if args.quick else (10, 50)
    sample = args.hold_sample or (400 if cuda else 4)
    rows = []
    for name in args.variants:
        rows.append(measure(name, args, warmup=warmup, iters=iters, sample=sample))
        print_table(rows[-1:])
        # rewritten after every variant, so a run cut short by its time limit keeps its rows
        path = write_result("physics_variants", args.device, rows, args.out, tag=args.tag)
    for r in rows:
        hold = "n/a" if r["hold_rate"] is None else f"{r['hold_rate']:.3f}"
        print(f"{r['variant']:>32}: env {r['env_control_steps_per_s']:9.0f}  raw {r['raw_control_steps_per_s']:9.0f}"
              f"  hold {hold}")
    print(f"wrote {path}")


def measure(name: str, args: argparse.Namespace, *, warmup: int, iters: int, sample: int) -> dict:
    """One variant's row: env and raw control steps/s, contacts per world, grasp hold."""
    scene = scene_for(VARIANTS[name])
    sizes = {k: v for k, v in VARIANTS[name].items() if k in ENV_KEYS}
    env = RotationEnv(RotationConfig(num_worlds=args.worlds, device=args.device, scene=scene, **sizes))
    opt = env.scene.mjm.opt
    t_env = bench_env(env, device=args.device, warmup=warmup, iters=iters)
    contacts = int(env.sim.d.nacon.numpy()[0]) / args.worlds  # after the last timed step
    raw_faults = torch.zeros((), dtype=torch.long, device=args.device)
    t_raw = bench_raw(env, device=args.device, warmup=warmup, iters=iters, moving=True, episode=32,
                      fault_count=raw_faults)  # fmt: skip
    return {
        "variant": name,
        "num_worlds": args.worlds,
        "box_box_primitive": scene.box_box_primitive,
        "ccd_iterations": int(opt.ccd_iterations),
        "ccd_tolerance": float(opt.ccd_tolerance),
        "nconmax": env.sim.nconmax,
        "njmax": env.sim.njmax,
        "multiccd": scene.multiccd,
        "self_collision": scene.hand.self_collision,
        "hull_vertices": scene.hull_vertices,
        "round_primitives": scene.round_primitives,
        "cone": scene.cone,
        "impratio": scene.impratio,
        "group_candidates": env.sim.group_candidates,
        "env_control_steps_per_s": args.worlds / t_env,
        "raw_control_steps_per_s": args.worlds / t_raw,
        "contacts_per_world": contacts,
        # the hold check runs at the default contact sizes: not a measure of ENV_KEYS variants
        "hold_rate": None if sizes else hold_rate(scene, sample=sample, device=args.device,
                                                  batch=min(args.worlds, 8192), cache_path=args.hold_cache),
        "hold_sample_per_variant": sample,
        "hold_cache": str(args.hold_cache),
        "sim_faults": int(env.fault_count.item()),
        # faulted worlds summed over the raw timing's steps (random finger motion, no rewind)
        "raw_fault_world_steps": int(raw_faults.item()),
    }


if __name__ == "__main__":
    main()
