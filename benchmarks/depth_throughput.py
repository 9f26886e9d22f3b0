"""Depth images/s of DexHier's surfel renderer vs. MuJoCo Warp's BVH renderer (and mujoco.Renderer).

Usage:
    python benchmarks/depth_throughput.py --device cuda --out benchmarks/results
    python benchmarks/depth_throughput.py --device cpu --quick          # sanity run

Same scene for all renderers (``build_scene``: the toy hand of ``dexhier.render.scenes``; swap
in the real hand scene there), same fixed camera (no FOV/pose noise, so the images agree),
per-world random finger curls and object poses. Kinematics come from classic MuJoCo and are
copied into MuJoCo Warp's Data, so only rendering is timed. On CUDA every renderer call is
captured once as a CUDA graph (wp.ScopedCapture) and replayed, timed with CUDA events; median
of repeats after warmup. Accuracy (IoU, median |err| mm on the object) is against mj_multiRay
ray casting on the first worlds; MuJoCo Warp's depth is segmented with its own seg output.
"""

from __future__ import annotations

import argparse
import datetime
import json
import pathlib
import subprocess
import time

import mujoco
import numpy as np
import torch
import trimesh
import warp as wp

from dexhier.render import (
    CameraConfig,
    DepthRenderer,
    DepthRendererConfig,
    OccluderSet,
    depth_metrics,
    sample_surface_points,
)
from dexhier.render.scenes import Scene, random_states, reference_depth, scene_batch, toy_hand_scene

ACC_WORLDS = 8


def build_scene(camera: CameraConfig) -> tuple[Scene, trimesh.Trimesh]:
    """The benchmark scene and its object mesh (replace with the real hand scene here)."""
    mesh = trimesh.creation.cylinder(radius=0.025, height=0.07, sections=64)
    return toy_hand_scene(mesh, camera=camera), mesh


def _time(fn, device: str, warmup: int, repeats: int, iters: int) -> float:
    """Median seconds per call of ``fn`` (graph-captured on CUDA)."""
    if device.startswith("cuda"):
        fn()  # load modules before capture
        with wp.ScopedCapture(device=device) as cap:
            fn()
        run = lambda: wp.capture_launch(cap.graph)  # noqa: E731
    else:
        run = fn
    for _ in range(warmup):
        run()
    wp.synchronize_device(device)
    times = []
    for _ in range(repeats):
        if device.startswith("cuda"):
            start, end = wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)
            wp.record_event(start)
            for _ in range(iters):
                run()
            wp.record_event(end)
            wp.synchronize_event(end)
            times.append(wp.get_event_elapsed_time(start, end) / 1e3 / iters)
        else:
            t0 = time.perf_counter()
            for _ in range(iters):
                run()
            wp.synchronize_device(device)
            times.append((time.perf_counter() - t0) / iters)
    return float(np.median(times))


def _pooled(pred: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    m = depth_metrics(pred, ref)
    return m["iou"], m["median_abs_err_mm"]


def bench_ours(scene, mesh, cam, batch, n, device, args, ref):
    r = DepthRenderer.from_mujoco(
        scene.model, num_worlds=n, occluder_geoms=scene.occluder_geoms,
        samples=[sample_surface_points(mesh, args.points)],
        config=DepthRendererConfig(camera=cam), device=device,
    )  # fmt: skip
    xs = [t.to(device) for t in (batch.geom_xpos, batch.geom_xmat, batch.obj_pos, batch.obj_quat)]
    variant = torch.zeros(n, dtype=torch.int32, device=device)
    sec = _time(lambda: r.render(*xs, variant), device, args.warmup, args.repeats, args.iters)
    depth = r.render(*xs, variant)[:ACC_WORLDS, 0].cpu().numpy()
    return sec, _pooled(depth, ref), r.camera


def _mjwarp_data(mjm, batch, n, device):
    import mujoco_warp as mjw

    d_cl = mujoco.MjData(mjm)
    mujoco.mj_forward(mjm, d_cl)
    m = mjw.put_model(mjm)
    d = mjw.make_data(mjm, nworld=n)
    d.geom_xpos.assign(wp.array(batch.geom_xpos.numpy(), dtype=wp.vec3, device=device))
    d.geom_xmat.assign(wp.array(batch.geom_xmat.numpy(), dtype=wp.mat33, device=device))
    d.cam_xpos.assign(np.repeat(d_cl.cam_xpos[None].astype(np.float32), n, 0))
    d.cam_xmat.assign(np.repeat(d_cl.cam_xmat.reshape(1, -1, 3, 3).astype(np.float32), n, 0))
    return m, d


def bench_mjwarp(scene, batch, n, res, device, args, ref):
    import mujoco_warp as mjw

    with wp.ScopedDevice(device):
        m, d = _mjwarp_data(scene.model, batch, n, device)
        rc = mjw.create_render_context(scene.model, nworld=n, cam_res=(res, res), render_rgb=False,
                                       render_depth=True, render_seg=False)  # fmt: skip

        def step():
            mjw.refit_bvh(m, d, rc)
            mjw.render(m, d, rc)

        sec = _time(step, device, args.warmup, args.repeats, args.iters)
        # accuracy: a small context with segmentation, first worlds only
        k = min(ACC_WORLDS, n)
        sub = scene_batch(scene, batch.qpos[:k])
        m2, d2 = _mjwarp_data(scene.model, sub, k, device)
        rc2 = mjw.create_render_context(scene.model, nworld=k, cam_res=(res, res), render_rgb=False,
                                        render_depth=True, render_seg=True)  # fmt: skip
        mjw.refit_bvh(m2, d2, rc2)
        mjw.render(m2, d2, rc2)
        depth = rc2.depth_data.numpy().reshape(k, res, res)
        seg = rc2.seg_data.numpy().reshape(k, res, res, 2)[..., 0]
        depth = np.where(np.isin(seg, scene.object_geoms), depth, 0.0)
    return sec, _pooled(depth, ref)


def bench_mujoco_cpu(scene, batch, res, args):
    try:
        renderer = mujoco.Renderer(scene.model, height=res, width=res)
    except Exception as exc:  # no OpenGL context here: record why, do not crash
        return None, f"unavailable: {type(exc).__name__}: {exc}"
    renderer.enable_depth_rendering()
    d = mujoco.MjData(scene.model)
    k = min(64, batch.qpos.shape[0])
    t0 = time.perf_counter()
    for w in range(k):
        d.qpos[:] = batch.qpos[w]
        mujoco.mj_kinematics(scene.model, d)
        mujoco.mj_camlight(scene.model, d)
        renderer.update_scene(d, camera="depth")
        renderer.render()
    sec = (time.perf_counter() - t0) / k
    renderer.close()
    return sec, "single CPU thread, unsegmented depth"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cuda")
    p.add_argument("--out", default="benchmarks/results")
    p.add_argument("--quick", action="store_true", help="small sizes (CPU sanity run)")
    p.add_argument("--points", type=int, default=1500, help="surface samples per object")
    p.add_argument("--skip-mjwarp", action="store_true")
    args = p.parse_args()
    wp.init()
    device = "cuda:0" if args.device == "cuda" else args.device
    worlds = [64, 256] if args.quick else [4096, 16384]
    resolutions = [64] if args.quick else [64, 128]
    args.warmup, args.repeats, args.iters = (1, 3, 2) if args.quick else (5, 7, 20)
    rows = []
    for res in resolutions:
        cam = CameraConfig(height=res, width=res, hfov_deg=(73.0, 73.0), pos_std=0.0, rot_std=0.0)
        scene, mesh = build_scene(cam)
        for n in worlds:
            qpos = random_states(scene, n, seed=0)
            batch = scene_batch(scene, qpos)
            sub = scene_batch(scene, qpos[:ACC_WORLDS])
            probe = DepthRenderer(num_worlds=ACC_WORLDS, samples=[sample_surface_points(mesh, 16)],
                                  occluders=OccluderSet.empty(),
                                  config=DepthRendererConfig(camera=cam))  # fmt: skip
            ref = reference_depth(scene, sub.qpos, probe.camera)
            sec, (iou, err), _ = bench_ours(scene, mesh, cam, batch, n, device, args, ref)
            ours = {"renderer": "dexhier_surfel", "num_worlds": n, "resolution": res,
                    "images_per_s": n / sec, "iou": iou, "median_abs_err_mm": err}  # fmt: skip
            rows.append(ours)
            mj_ips = None
            if not args.skip_mjwarp:
                try:
                    msec, (miou, merr) = bench_mjwarp(scene, batch, n, res, device, args, ref)
                    mj_ips = n / msec
                    rows.append({"renderer": "mjwarp_bvh", "num_worlds": n, "resolution": res,
                                 "images_per_s": mj_ips, "speedup_vs_mjwarp": 1.0,
                                 "iou": miou, "median_abs_err_mm": merr})  # fmt: skip
                except Exception as exc:
                    rows.append({"renderer": "mjwarp_bvh", "num_worlds": n, "resolution": res,
                                 "images_per_s": None, "note": f"failed: {type(exc).__name__}: {exc}"})  # fmt: skip
            ours["speedup_vs_mjwarp"] = None if mj_ips is None else ours["images_per_s"] / mj_ips
            for row in (ours, rows[-1]) if rows[-1] is not ours else (ours,):
                print(row, flush=True)
        csec, note = bench_mujoco_cpu(scene, batch, res, args)
        rows.append({"renderer": "mujoco_renderer_cpu", "num_worlds": 1, "resolution": res,
                     "images_per_s": None if csec is None else 1.0 / csec,
                     "speedup_vs_mjwarp": None, "iou": None, "median_abs_err_mm": None, "note": note})  # fmt: skip
        print(rows[-1], flush=True)
    card = torch.cuda.get_device_name() if device.startswith("cuda") else "cpu"
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             check=True).stdout.strip()  # fmt: skip
    except Exception:
        rev = "unknown"
    now = datetime.datetime.now(datetime.timezone.utc)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"depth_throughput-{card.replace(' ', '_')}-{now.date().isoformat()}.json"
    result = {"benchmark": "depth_throughput", "device": card, "git": rev, "date": now.isoformat(),
              "quick": args.quick, "points_per_object": args.points, "rows": rows}  # fmt: skip
    path.write_text(json.dumps(result, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
