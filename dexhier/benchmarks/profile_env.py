"""Where a RotationEnv control step spends its time: a torch.profiler breakdown.

Profiles ``steps`` calls of TorchRL's ``step_and_maybe_reset`` (random actions, natural
resets) after a warm-up, and writes the top operators by device and by host time plus a
Chrome trace. Companion of ``env_throughput.py`` for the "say where the time goes" part.

    python benchmarks/profile_env.py --device cuda --worlds 16384
    python benchmarks/profile_env.py --device cuda --worlds 16384 --depth   # + the renderer's kernels
    python benchmarks/profile_env.py --device cpu --worlds 8 --steps 3     # sanity run
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile, record_function

from dexhier.benchmarks.common import card_slug, results_dir, write_profile
from dexhier.envs import RotationConfig, RotationEnv, SceneConfig


def convex_kernel_labels() -> dict[str, str]:
    """Names MuJoCo Warp's narrow-phase kernels by geom pair, e.g. ``{"ccd_kernel_..._78c34f5e": "BOX-MESH"}``.

    Its convex kernels are built per pair type and profile under hashed names only; the
    builder's cache (private, read after the run) holds each kernel with its geom types.
    """
    try:
        from mujoco_warp._src.types import GeomType
        from mujoco_warp._src.warp_util import _KERNEL_CACHE
    except ImportError as e:  # a MuJoCo Warp without this cache: the table keeps hashed names
        print(f"warning: no convex kernel labels ({e})", file=sys.stderr)
        return {}
    labels = {}
    for key, kernel in _KERNEL_CACHE.items():
        if key[-1] in ("ccd_kernel_builder", "ccd_hfield_kernel_builder"):
            labels[kernel.get_mangled_name()] = f"{GeomType(key[0]).name}-{GeomType(key[1]).name}"
    return labels


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--worlds", type=int, default=16384)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--rows", type=int, default=25)
    p.add_argument("--depth", action="store_true", help="render depth too (its kernels join the table)")
    p.add_argument("--group-candidates", action=argparse.BooleanOptionalAction, default=None,
                   help="SceneConfig.group_candidates: narrow phase on type-sorted candidates "
                        "(default: the config's, on for CUDA)")
    p.add_argument("--out", default=str(results_dir("profile")))
    args = p.parse_args()
    scene = SceneConfig(group_candidates=args.group_candidates)
    env = RotationEnv(RotationConfig(num_worlds=args.worlds, device=args.device, depth=args.depth, scene=scene))
    gen = torch.Generator(device=args.device).manual_seed(0)
    td = env.reset()

    def step(t):
        t["action"] = torch.rand(env.batch_size + (16,), generator=gen, device=args.device) * 2 - 1
        return env.step_and_maybe_reset(t)[1]

    for _ in range(5):
        td = step(td)
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if args.device.startswith("cuda") else [])
    with profile(activities=activities) as prof:
        for _ in range(args.steps):
            with record_function("control_step"):
                td = step(td)
        if args.device.startswith("cuda"):
            torch.cuda.synchronize()
    out = Path(args.out)
    grouped = env.sim.group_candidates
    slug = card_slug(args.device) + ("-depth" if args.depth else "") + ("-grouped" if grouped else "-ungrouped")
    out.mkdir(parents=True, exist_ok=True)
    prof.export_chrome_trace(str(out / f"profile_env-{slug}-trace.json"))
    path = write_profile(prof, out / f"profile_env-{slug}.json", benchmark="profile_env", device=args.device,
                         rows=args.rows, num_worlds=args.worlds, steps=args.steps,
                         group_candidates=grouped, convex_kernels=convex_kernel_labels())
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
