"""Depth images/s of DexHier's surfel renderer vs. MuJoCo Warp's BVH renderer (and mujoco.Renderer),
on the real Allegro hand + object scene.

Usage:
    python benchmarks/depth_throughput.py --device cuda
    python benchmarks/depth_throughput.py --device cpu --quick --out /tmp/depthbench   # sanity run

Scene: ``dexhier.envs.scene.build_scene`` with the training objects (6 objects x 3 scales = 18
variants); world ``w`` holds variant ``w % V`` in a grasp drawn from the shipped grasp cache, so
the fingers sit around the object and the hand's boxes and capsules occlude it as in training.
Camera: the env's ``HORA_DEPTH_CAMERA`` at its nominal pose with its mid-range FOV and no pose
noise, so every renderer sees the same image (the model's "depth" camera, a targetbody camera,
is rewritten to that fixed pose and FOV for MuJoCo's renderers).

Renderers (rows ``renderer``):
- ``dexhier_surfel``: ``DepthRenderer`` with the env's scene and surfels (``--points`` per
  variant on the render mesh; hand boxes/capsules occlude analytically) and the precise
  kernels (``fast_math=False``): the CPU default.
- ``dexhier_surfel_fast_math`` (with ``--fast-math``, CUDA): the same with
  ``DepthRendererConfig(fast_math=True)``, which is what the env uses on CUDA (the renderer's
  default ``None``); timed in the same run for the comparison.
- ``mjwarp_bvh``: ``create_render_context`` + ``refit_bvh`` + ``render``, depth only. Per-world
  variants go through MuJoCo Warp's batched model fields (``put_model`` with batch size V for the
  object geom's fields: world ``w`` reads row ``w % V``). It ray-casts the object's collision
  mesh, which is the convex hull of the render mesh (what MuJoCo simulates).
- ``mujoco_renderer``: ``mujoco.Renderer`` (OpenGL rasteriser), one world at a time, in a child
  process (``dexhier.benchmarks.depth_baselines``) so that a missing OpenGL (MUJOCO_GL=egl, then osmesa, then
  glfw) only costs a row noting 'unavailable: reason'. Its time includes the per-world kinematics and scene update.

Only rendering is timed: kinematics come from classic MuJoCo (per world, with its variant's model
rows) and are copied into each renderer's inputs. On CUDA every renderer call is captured once as
a CUDA graph (``wp.ScopedCapture``) and replayed, timed with CUDA events; median of repeats after
warm-up. Accuracy (IoU, median |err| mm on the object) is against ``raycast_depth``
(``mj_multiRay``, which also sees the hull) on the first 8 worlds: variants 0-7, the three
cylinders, which are convex, so hull and render mesh agree there. MuJoCo Warp's and
mujoco.Renderer's depth are segmented with their own segmentation output.
"""

from __future__ import annotations

import argparse
import time
import traceback

import numpy as np
import torch
import warp as wp

from dexhier.benchmarks.common import print_table, results_dir, write_result
from dexhier.benchmarks.depth_baselines import bench_mjwarp, bench_mujoco_renderer, mjwarp_model
from dexhier.benchmarks.depth_setup import (
    ACC_WORLDS,
    bench_camera,
    camera_pose,
    fix_camera,
    free_memory,
    grasp_states,
    kinematics,
    load_scene,
    make_samples,
    reference,
    time_call,
)
from dexhier.envs.config import InHandConfig
from dexhier.envs.objects import TRAIN_OBJECTS
from dexhier.render import DepthRenderer, DepthRendererConfig, PinholeCamera, depth_metrics

ROW_KEYS = ("renderer", "num_worlds", "resolution", "images_per_s", "speedup_vs_mjwarp", "iou",
            "median_abs_err_mm", "note")


def bench_ours(scene, samples, cam_cfg, kin, variant, n, device, timing, *, fast_math: bool = False,
               splat_scale: float = DepthRendererConfig.splat_scale):
    """(seconds per call, depth of the first worlds [k, H, W])."""
    r = DepthRenderer.from_mujoco(
        scene.mjm, num_worlds=n, occluder_geoms=[int(g) for g in scene.hand_geoms], samples=samples,
        config=DepthRendererConfig(camera=cam_cfg, fast_math=fast_math, splat_scale=splat_scale), device=device,
    )  # fmt: skip
    xs = [kin[k][:n] for k in ("geom_xpos", "geom_xmat", "obj_pos", "obj_quat")]
    var = variant[:n]
    sec = time_call(lambda: r.render(*xs, var), device, *timing)
    r.render(*xs, var)
    wp.synchronize_device(r.wp_device)  # Warp's stream is not torch's
    return sec, r.depth[:ACC_WORLDS, 0].cpu().numpy()


# -- main --------------------------------------------------------------------------------------
def _row(renderer, n, res, ips=None, speedup=None, iou=None, err=None, note="") -> dict:
    return dict(zip(ROW_KEYS, (renderer, n, res, ips, speedup, iou, err, note), strict=True))


def _progress(row: dict) -> None:
    """One short line per row (the notes are printed once at the end)."""
    brief = {k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items() if k != "note"}
    if row["images_per_s"] is None:
        brief["note"] = row["note"][:300]
    print(brief, flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cuda")
    p.add_argument("--out", default=str(results_dir("depth_throughput")))
    p.add_argument("--quick", action="store_true", help="small sizes (CPU sanity run)")
    p.add_argument("--worlds", type=int, nargs="+", help="world counts (default 4096 16384; quick 64 256)")
    p.add_argument("--resolutions", type=int, nargs="+", help="square image sizes (default 64 128; quick 64)")
    p.add_argument("--objects", nargs="+", default=list(TRAIN_OBJECTS), help="scene objects (default: training set)")
    p.add_argument("--points", type=int, default=InHandConfig.depth_points, help="surfels per variant (env default)")
    p.add_argument("--splat-scale", type=float, default=DepthRendererConfig.splat_scale,
                   help="surfel disk radius / sample spacing (renderer default)")
    p.add_argument("--mujoco-worlds", type=int, default=64, help="worlds mujoco.Renderer renders one by one")
    p.add_argument("--tag", default="", help="suffix of the result file name")
    p.add_argument("--fast-math", action="store_true",
                   help="also time DepthRendererConfig(fast_math=True), the CUDA default (rows dexhier_surfel_fast_math)")
    p.add_argument("--skip-mjwarp", action="store_true")
    p.add_argument("--skip-mujoco", action="store_true")
    args = p.parse_args()
    wp.init()
    device = "cuda:0" if args.device == "cuda" else args.device
    worlds = args.worlds or ([64, 256] if args.quick else [4096, 16384])
    resolutions = args.resolutions or ([64] if args.quick else [64, 128])
    timing = (1, 3, 2) if args.quick else (3, 5, 20)  # warmup, repeats, iters per repeat
    if args.fast_math and not device.startswith("cuda"):
        p.error("--fast-math is a CUDA compile option; drop it on the CPU")
    fast_math = (False, True) if args.fast_math else (False,)
    t_start = time.perf_counter()

    scene = load_scene(tuple(args.objects))
    nmax = max(worlds)
    qpos, variant = grasp_states(scene, nmax)
    kin_np = kinematics(scene, qpos, variant)
    kin = {k: torch.from_numpy(v).to(device) for k, v in kin_np.items()}
    variant_t = torch.as_tensor(variant, dtype=torch.int32, device=device)
    samples = make_samples(scene, args.points)
    V = scene.num_variants
    print(f"scene: {V} variants of {', '.join(args.objects)}; {nmax} grasp states; set-up "
          f"{time.perf_counter() - t_start:.1f} s", flush=True)
    scene_note = f"real Allegro hand + {V} variants ({'/'.join(args.objects)}) round-robin, cached grasps"
    ours_note = (f"{scene_note}; {args.points} surfels/variant (splat scale {args.splat_scale:g}) on the render mesh, hand boxes+capsules "
                 f"occlude; timed: render() only")
    mjw_note = (f"{scene_note}; depth only, timed: refit_bvh+render; object = its collision geoms (convex "
                f"hull of the render mesh, or the cylinder or sphere it is), variants via batched geom fields")
    acc_note = (f"accuracy vs mj_multiRay on worlds 0-{ACC_WORLDS - 1} (variants "
                f"{', '.join(v.mesh_name for v in scene.variants[:ACC_WORLDS])})")
    if device.startswith("cuda"):
        ours_note += ", CUDA graph"
        mjw_note += ", CUDA graph"

    rows, job = [], {"objects": np.array(args.objects), "resolutions": np.array(resolutions),
                     "qpos": qpos[:args.mujoco_worlds], "variant": variant[:args.mujoco_worlds]}
    for res in resolutions:
        cam_cfg = bench_camera(res)
        cam = PinholeCamera(cam_cfg, 1)
        cam_pos, cam_rot, fovy = camera_pose(cam)
        fix_camera(scene.mjm, cam_pos, cam_rot, fovy)
        ref = reference(scene, qpos[:ACC_WORLDS], variant[:ACC_WORLDS], cam)
        job.update({f"cam_pos_{res}": cam_pos, f"cam_rot_{res}": cam_rot, f"cam_fovy_{res}": fovy,
                    f"ref_{res}": ref})
        m = None
        if not args.skip_mjwarp:
            try:
                m = mjwarp_model(scene, device)
            except Exception as exc:
                traceback.print_exc()
                m = exc
        for n in worlds:
            k = min(ACC_WORLDS, n)
            ours = []
            for fast in fast_math:
                name = "dexhier_surfel_fast_math" if fast else "dexhier_surfel"
                try:
                    sec, depth = bench_ours(scene, samples, cam_cfg, kin, variant_t, n, device, timing, fast_math=fast,
                                           splat_scale=args.splat_scale)
                    met = depth_metrics(depth[:k], ref[:k])
                    ours.append(_row(name, n, res, n / sec, None, met["iou"], met["median_abs_err_mm"],
                                     f"{ours_note}{'; CUDA fast math' if fast else ''}; {acc_note}"))
                except Exception as exc:
                    traceback.print_exc()
                    ours.append(_row(name, n, res, note=f"failed: {type(exc).__name__}: {exc}"))
                free_memory(device)
            rows.extend(ours)
            mj = None
            if not args.skip_mjwarp:
                try:
                    if isinstance(m, Exception):
                        raise m
                    msec, mdepth = bench_mjwarp(scene, m, kin_np, n, res, cam_pos, cam_rot, device, timing)
                    met = depth_metrics(mdepth, ref[:k])
                    mj = _row("mjwarp_bvh", n, res, n / msec, 1.0, met["iou"], met["median_abs_err_mm"],
                              f"{mjw_note}; {acc_note}")
                    for row in ours:
                        if row["images_per_s"] is not None:
                            row["speedup_vs_mjwarp"] = row["images_per_s"] / mj["images_per_s"]
                except Exception as exc:
                    traceback.print_exc()
                    mj = _row("mjwarp_bvh", n, res, note=f"failed: {type(exc).__name__}: {exc}")
                free_memory(device)
                rows.append(mj)
            for row in ours + ([mj] if mj else []):
                _progress(row)
        del m

    tag = "-".join(t for t in ("quick" if args.quick else "", args.tag) if t)
    write_result("depth_throughput", device, rows, args.out, tag=tag)  # again below, with mujoco rows
    if not args.skip_mujoco:
        res_mj, how = bench_mujoco_renderer(job, timeout=60.0)
        for res in resolutions:
            if res_mj is None:
                rows.append(_row("mujoco_renderer", 1, res, note=f"unavailable: {how}"))
            else:
                r = res_mj[res]
                rows.append(_row("mujoco_renderer", 1, res, 1.0 / r["sec"], None, r["iou"], r["err"],
                                 f"MUJOCO_GL={how}, GL_RENDERER={r['gl']}; one world at a time over "
                                 f"{r['worlds']} worlds, single thread, time includes kinematics + "
                                 f"update_scene + readback; {acc_note} (segmented by its seg render)"))
            _progress(rows[-1])

    path = write_result("depth_throughput", device, rows, args.out, tag=tag)
    print(f"wrote {path} (total {time.perf_counter() - t_start:.0f} s)")
    notes = {}
    for r in rows:
        notes.setdefault(r["renderer"], set()).add(r["note"])
    for name, ns in notes.items():
        for note in sorted(ns):
            print(f"note {name}: {note}")
    print_table([{k: v for k, v in r.items() if k != "note"} for r in rows])


if __name__ == "__main__":
    main()
