"""Depth images/s of DexHier's surfel renderer vs. MuJoCo Warp's BVH renderer (and mujoco.Renderer),
on the real Allegro hand + object scene.

Usage:
    python benchmarks/depth_throughput.py --device cuda --out benchmarks/results
    python benchmarks/depth_throughput.py --device cpu --quick --out /tmp/depthbench   # sanity run

Scene: ``dexhier.envs.scene.build_scene`` with the training objects (6 objects x 3 scales = 18
variants); world ``w`` holds variant ``w % V`` in a grasp drawn from the shipped grasp cache, so
the fingers sit around the object and the hand's boxes and capsules occlude it as in training.
Camera: the env's ``HORA_DEPTH_CAMERA`` at its nominal pose with its mid-range FOV and no pose
noise, so every renderer sees the same image (the model's "depth" camera, a targetbody camera,
is rewritten to that fixed pose and FOV for MuJoCo's renderers).

Renderers (rows ``renderer``):
- ``dexhier_surfel``: ``DepthRenderer`` as the env builds it (``--points`` surfels per variant on
  the render mesh; hand boxes/capsules occlude analytically).
- ``mjwarp_bvh``: ``create_render_context`` + ``refit_bvh`` + ``render``, depth only. Per-world
  variants go through MuJoCo Warp's batched model fields (``put_model`` with batch size V for the
  object geom's fields: world ``w`` reads row ``w % V``). It ray-casts the object's collision
  mesh, which is the convex hull of the render mesh (what MuJoCo simulates).
- ``mujoco_renderer``: ``mujoco.Renderer`` (OpenGL rasteriser), one world at a time, in a child
  process so that a missing OpenGL (MUJOCO_GL=egl, then osmesa, then glfw) only costs a row
  noting 'unavailable: reason'. Its time includes the per-world kinematics and scene update.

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
import dataclasses
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import mujoco
import numpy as np
import torch
import warp as wp

sys.path.insert(0, str(Path(__file__).parent))
from common import print_table, time_per_call, write_result  # noqa: E402

from dexhier.envs.config import HORA_DEPTH_CAMERA, InHandConfig  # noqa: E402
from dexhier.envs.grasp_cache import DEFAULT_CACHE, GraspCache, check_covers, set_grasp_qpos  # noqa: E402
from dexhier.envs.objects import TRAIN_OBJECTS  # noqa: E402
from dexhier.envs.scene import VARIANT_FIELDS, Scene, SceneConfig, build_scene  # noqa: E402
from dexhier.render import (  # noqa: E402
    CameraConfig,
    DepthRenderer,
    DepthRendererConfig,
    PinholeCamera,
    depth_metrics,
    raycast_depth,
    sample_surface_points,
)

ACC_WORLDS = 8
CAMERA = "depth"
ROW_KEYS = ("renderer", "num_worlds", "resolution", "images_per_s", "speedup_vs_mjwarp", "iou",
            "median_abs_err_mm", "note")
GEOM_FIELDS = tuple(name for name, kind in VARIANT_FIELDS if kind == "geom")
GL_BACKENDS = ("egl", "osmesa", "glfw")


# -- scene, states, camera ---------------------------------------------------------------------
def bench_camera(res: int) -> CameraConfig:
    """The env's camera at ``res`` x ``res``: nominal pose, mid-range FOV, no noise."""
    lo, hi = HORA_DEPTH_CAMERA.hfov_deg
    mid = 0.5 * (lo + hi)
    return dataclasses.replace(HORA_DEPTH_CAMERA, height=res, width=res, hfov_deg=(mid, mid),
                               pos_std=0.0, rot_std=0.0)


def load_scene(objects: tuple[str, ...]) -> Scene:
    """The hand + object scene (``Scene.use_variant`` keeps classic ray casts whole)."""
    return build_scene(SceneConfig(objects=tuple(objects)))


def grasp_states(scene: Scene, num_worlds: int, *, seed: int = 0,
                 cache: GraspCache | None = None) -> tuple[np.ndarray, np.ndarray]:
    """qpos ``[N, nq]`` (float64) and variant ``[N]``: world w holds variant w % V in a cached grasp."""
    cache = cache or GraspCache.load(DEFAULT_CACHE)
    rng = np.random.default_rng(seed)
    variant = np.arange(num_worlds) % scene.num_variants
    qpos = np.tile(scene.mjm.qpos0, (num_worlds, 1))
    check_covers(cache, scene)
    for v, var in enumerate(scene.variants):
        rows = cache.grasps[var.mesh_name]
        worlds = np.nonzero(variant == v)[0]
        qpos[worlds] = set_grasp_qpos(qpos[worlds], rows[rng.integers(len(rows), size=len(worlds))].astype(np.float64),
                                      scene.object_qpos)
    return qpos, variant


def kinematics(scene: Scene, qpos: np.ndarray, variant: np.ndarray) -> dict[str, np.ndarray]:
    """Classic-MuJoCo geom poses and object body pose of every world (float32)."""
    m, n = scene.mjm, qpos.shape[0]
    d = mujoco.MjData(m)
    out = {"geom_xpos": np.zeros((n, m.ngeom, 3), np.float32),
           "geom_xmat": np.zeros((n, m.ngeom, 3, 3), np.float32),
           "obj_pos": np.zeros((n, 3), np.float32), "obj_quat": np.zeros((n, 4), np.float32)}
    for v in np.unique(variant):
        scene.use_variant(int(v))
        for w in np.nonzero(variant == v)[0]:
            d.qpos[:] = qpos[w]
            mujoco.mj_kinematics(m, d)
            out["geom_xpos"][w] = d.geom_xpos
            out["geom_xmat"][w] = d.geom_xmat.reshape(-1, 3, 3)
            out["obj_pos"][w] = d.xpos[scene.object_body]
            out["obj_quat"][w] = d.xquat[scene.object_body]
    scene.use_variant(0)
    return out


def fix_camera(mjm: mujoco.MjModel, pos: np.ndarray, rot: np.ndarray, fovy: float) -> int:
    """Turns the model's "depth" camera into a fixed world camera at ``pos``/``rot``/``fovy``."""
    cid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
    if cid < 0 or mjm.cam_bodyid[cid] != 0:
        raise ValueError(f"the scene needs a camera {CAMERA!r} on the world body")
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rot, np.float64).reshape(-1))
    mjm.cam_mode[cid] = int(mujoco.mjtCamLight.mjCAMLIGHT_FIXED)
    mjm.cam_targetbodyid[cid] = -1
    mjm.cam_pos[cid] = pos
    mjm.cam_quat[cid] = quat
    mjm.cam_fovy[cid] = fovy
    return cid


def camera_pose(cam: PinholeCamera) -> tuple[np.ndarray, np.ndarray, float]:
    """World 0's camera position, camera-to-world rotation and vertical FOV (all worlds agree)."""
    return (cam.pos[0].cpu().double().numpy(), cam.rot[0].cpu().double().numpy(),
            float(cam.fovy_deg()[0]))


def reference(scene: Scene, qpos: np.ndarray, variant: np.ndarray, cam: PinholeCamera) -> np.ndarray:
    """Ray-cast segmented depth ``[k, H, W]`` of the first ``k`` worlds, hand included."""
    m, cfg = scene.mjm, cam.config
    d = mujoco.MjData(m)
    out = np.zeros((qpos.shape[0], cfg.height, cfg.width), np.float32)
    for w in range(qpos.shape[0]):
        scene.use_variant(int(variant[w]))
        d.qpos[:] = qpos[w]
        mujoco.mj_kinematics(m, d)
        out[w] = raycast_depth(m, d, cam_pos=cam.pos[0].cpu().numpy(), cam_rot=cam.rot[0].cpu().numpy(),
                               intrinsics=cam.intrinsics[0].cpu().numpy(), height=cfg.height,
                               width=cfg.width, object_geoms=[scene.object_geom])
    scene.use_variant(0)
    return out


# -- timing ------------------------------------------------------------------------------------
def time_call(fn, device: str, warmup: int, repeats: int, iters: int) -> float:
    """Median seconds per call of ``fn``: graph-captured and event-timed on CUDA."""
    if not device.startswith("cuda"):
        return time_per_call(fn, device="cpu", warmup=warmup, iters=iters, repeats=repeats)
    with wp.ScopedDevice(device):
        torch.cuda.synchronize()
        fn()  # load modules and build lazy state before capture
        wp.synchronize_device(device)
        with wp.ScopedCapture(device=device) as cap:
            fn()
        graph = cap.graph
        for _ in range(warmup):
            wp.capture_launch(graph)
        wp.synchronize_device(device)
        times = []
        for _ in range(repeats):
            start = wp.Event(device, enable_timing=True)
            end = wp.Event(device, enable_timing=True)
            wp.record_event(start)
            for _ in range(iters):
                wp.capture_launch(graph)
            wp.record_event(end)
            wp.synchronize_event(end)
            times.append(wp.get_event_elapsed_time(start, end) / 1e3 / iters)
        del graph, cap
    return float(np.median(times))


def _free(device: str) -> None:
    gc.collect()
    if device.startswith("cuda"):
        wp.synchronize_device(device)
        torch.cuda.empty_cache()


# -- renderers ---------------------------------------------------------------------------------
def make_samples(scene: Scene, points: int) -> list:
    """Surface samples of each variant's render mesh, seeded as the env seeds them."""
    return [sample_surface_points(scene.assets[v.object_name].scaled(v.scale)[0], points, seed=k)
            for k, v in enumerate(scene.variants)]


def bench_ours(scene, samples, cam_cfg, kin, variant, n, device, timing):
    """(seconds per call, depth of the first worlds [k, H, W])."""
    r = DepthRenderer.from_mujoco(
        scene.mjm, num_worlds=n, occluder_geoms=[int(g) for g in scene.hand_geoms], samples=samples,
        config=DepthRendererConfig(camera=cam_cfg), device=device,
    )  # fmt: skip
    xs = [kin[k][:n] for k in ("geom_xpos", "geom_xmat", "obj_pos", "obj_quat")]
    var = variant[:n]
    sec = time_call(lambda: r.render(*xs, var), device, *timing)
    r.render(*xs, var)
    wp.synchronize_device(r.wp_device)  # Warp's stream is not torch's
    return sec, r.depth[:ACC_WORLDS, 0].cpu().numpy()


def mjwarp_model(scene: Scene, device: str):
    """MuJoCo Warp model with the object geom's fields batched per variant (world w: row w % V)."""
    import mujoco_warp as mjw

    V, g = scene.num_variants, scene.object_geom
    with wp.ScopedDevice(device):
        m = mjw.put_model(scene.mjm, batch_sizes={f: V for f in GEOM_FIELDS})
    for name in GEOM_FIELDS:
        arr = getattr(m, name)
        host = arr.numpy()
        host[:, g] = scene.variant_rows[name].reshape(host[:, g].shape)
        arr.assign(host)
    return m


def _mjwarp_data(scene, kin, n, cam_pos, cam_rot, device):
    import mujoco_warp as mjw

    mjm = scene.mjm
    d = mjw.make_data(mjm, nworld=n, nconmax=8, njmax=16)  # render only: no contacts, no constraints
    d.geom_xpos.assign(np.ascontiguousarray(kin["geom_xpos"][:n]))
    d.geom_xmat.assign(np.ascontiguousarray(kin["geom_xmat"][:n]))
    d.cam_xpos.assign(np.broadcast_to(cam_pos.astype(np.float32), (n, mjm.ncam, 3)).copy())
    d.cam_xmat.assign(np.broadcast_to(cam_rot.astype(np.float32), (n, mjm.ncam, 3, 3)).copy())
    return d


def _time_mjwarp(scene, m, kin, n, res, cam_pos, cam_rot, device, timing) -> float:
    import mujoco_warp as mjw

    d = _mjwarp_data(scene, kin, n, cam_pos, cam_rot, device)
    rc = mjw.create_render_context(scene.mjm, nworld=n, cam_res=(res, res), render_rgb=False,
                                   render_depth=True, render_seg=False, cam_active=[CAMERA])  # fmt: skip

    def step():
        mjw.refit_bvh(m, d, rc)
        mjw.render(m, d, rc)

    return time_call(step, device, *timing)


def bench_mjwarp(scene, m, kin, n, res, cam_pos, cam_rot, device, timing):
    """(seconds per call of refit_bvh + render, segmented depth of the first worlds [k, H, W])."""
    import mujoco_warp as mjw

    with wp.ScopedDevice(device):
        sec = _time_mjwarp(scene, m, kin, n, res, cam_pos, cam_rot, device, timing)
        _free(device)
        # accuracy: a small context with segmentation, first worlds only (same batched model)
        k = min(ACC_WORLDS, n)
        d = _mjwarp_data(scene, kin, k, cam_pos, cam_rot, device)
        rc = mjw.create_render_context(scene.mjm, nworld=k, cam_res=(res, res), render_rgb=False,
                                       render_depth=True, render_seg=True, cam_active=[CAMERA])  # fmt: skip
        mjw.refit_bvh(m, d, rc)
        mjw.render(m, d, rc)
        depth = rc.depth_data.numpy().reshape(k, res, res)
        seg = rc.seg_data.numpy().reshape(k, res, res, 2)
    obj = (seg[..., 0] == scene.object_geom) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
    return sec, np.where(obj, depth, 0.0).astype(np.float32)


def _mujoco_renderer_child(path: str) -> None:
    """Child process: mujoco.Renderer timings and accuracy; prints one JSON line last."""
    ctx = mujoco.GLContext(16, 16)  # fail fast, before building the scene, when there is no OpenGL
    ctx.make_current()
    ctx.free()
    with np.load(path) as f:
        job = {k: f[k] for k in f.files}
    scene = load_scene(tuple(str(o) for o in job["objects"]))
    qpos, variant = job["qpos"], job["variant"]
    m, out = scene.mjm, {}
    d = mujoco.MjData(m)
    for res in (int(r) for r in job["resolutions"]):
        fix_camera(m, job[f"cam_pos_{res}"], job[f"cam_rot_{res}"], float(job[f"cam_fovy_{res}"]))
        renderer = mujoco.Renderer(m, height=res, width=res)
        try:
            from OpenGL import GL

            gl = GL.glGetString(GL.GL_RENDERER).decode()
        except Exception:
            gl = "unknown"

        def frame(w: int, renderer=renderer) -> np.ndarray:
            scene.use_variant(int(variant[w]))
            d.qpos[:] = qpos[w]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_camlight(m, d)
            renderer.update_scene(d, camera=CAMERA)
            return renderer.render()

        renderer.enable_depth_rendering()
        frame(0)
        t0 = time.perf_counter()
        for w in range(qpos.shape[0]):
            frame(w)
        sec = (time.perf_counter() - t0) / qpos.shape[0]
        k = job[f"ref_{res}"].shape[0]
        depth = np.stack([frame(w).copy() for w in range(k)])
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        seg = np.stack([frame(w).copy() for w in range(k)])
        renderer.close()
        obj = (seg[..., 0] == scene.object_geom) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
        met = depth_metrics(np.where(obj, depth, 0.0), job[f"ref_{res}"])
        out[res] = {"sec": sec, "iou": met["iou"], "err": met["median_abs_err_mm"], "gl": gl,
                    "worlds": int(qpos.shape[0])}
    scene.use_variant(0)
    print(json.dumps(out))


def bench_mujoco_renderer(job: dict, timeout: float) -> tuple[dict | None, str]:
    """Runs the child with each OpenGL backend in turn; (results by resolution, backend or reason)."""
    backends = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else list(GL_BACKENDS)
    reasons = []
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "job.npz")
        np.savez(path, **job)
        for gl in backends:
            env = {**os.environ, "MUJOCO_GL": gl}
            env.pop("PYOPENGL_PLATFORM", None)
            if gl in ("egl", "osmesa"):
                env["PYOPENGL_PLATFORM"] = gl
            try:
                p = subprocess.run([sys.executable, os.path.abspath(__file__), "--mujoco-renderer-child", path], env=env,
                                   capture_output=True, text=True, timeout=timeout)  # fmt: skip
            except subprocess.TimeoutExpired:
                reasons.append(f"{gl}: timed out after {timeout:.0f} s")
                continue
            last = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""
            if p.returncode == 0 and last.startswith("{"):
                return {int(k): v for k, v in json.loads(last).items()}, gl
            err = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
            reasons.append(f"{gl}: rc {p.returncode}: {err[-1][:160] if err else 'no output'}")
    return None, "; ".join(reasons)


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
    p.add_argument("--out", default="benchmarks/results")
    p.add_argument("--quick", action="store_true", help="small sizes (CPU sanity run)")
    p.add_argument("--worlds", type=int, nargs="+", help="world counts (default 4096 16384; quick 64 256)")
    p.add_argument("--resolutions", type=int, nargs="+", help="square image sizes (default 64 128; quick 64)")
    p.add_argument("--objects", nargs="+", default=list(TRAIN_OBJECTS), help="scene objects (default: training set)")
    p.add_argument("--points", type=int, default=InHandConfig.depth_points, help="surfels per variant (env default)")
    p.add_argument("--mujoco-worlds", type=int, default=64, help="worlds mujoco.Renderer renders one by one")
    p.add_argument("--tag", default="", help="suffix of the result file name")
    p.add_argument("--skip-mjwarp", action="store_true")
    p.add_argument("--skip-mujoco", action="store_true")
    p.add_argument("--mujoco-renderer-child", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.mujoco_renderer_child:
        _mujoco_renderer_child(args.mujoco_renderer_child)
        return
    wp.init()
    device = "cuda:0" if args.device == "cuda" else args.device
    worlds = args.worlds or ([64, 256] if args.quick else [4096, 16384])
    resolutions = args.resolutions or ([64] if args.quick else [64, 128])
    timing = (1, 3, 2) if args.quick else (3, 5, 20)  # warmup, repeats, iters per repeat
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
    ours_note = (f"{scene_note}; {args.points} surfels/variant on the render mesh, hand boxes+capsules "
                 f"occlude; timed: render() only")
    mjw_note = (f"{scene_note}; depth only, timed: refit_bvh+render; object = its collision mesh (convex "
                f"hull of the render mesh), variants via batched geom fields")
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
            try:
                sec, depth = bench_ours(scene, samples, cam_cfg, kin, variant_t, n, device, timing)
                met = depth_metrics(depth[:k], ref[:k])
                ours = _row("dexhier_surfel", n, res, n / sec, None, met["iou"], met["median_abs_err_mm"],
                            f"{ours_note}; {acc_note}")
            except Exception as exc:
                traceback.print_exc()
                ours = _row("dexhier_surfel", n, res, note=f"failed: {type(exc).__name__}: {exc}")
            _free(device)
            rows.append(ours)
            if args.skip_mjwarp:
                _progress(ours)
                continue
            try:
                if isinstance(m, Exception):
                    raise m
                msec, mdepth = bench_mjwarp(scene, m, kin_np, n, res, cam_pos, cam_rot, device, timing)
                met = depth_metrics(mdepth, ref[:k])
                mj = _row("mjwarp_bvh", n, res, n / msec, 1.0, met["iou"], met["median_abs_err_mm"],
                          f"{mjw_note}; {acc_note}")
                if ours["images_per_s"] is not None:
                    ours["speedup_vs_mjwarp"] = ours["images_per_s"] / mj["images_per_s"]
            except Exception as exc:
                traceback.print_exc()
                mj = _row("mjwarp_bvh", n, res, note=f"failed: {type(exc).__name__}: {exc}")
            _free(device)
            rows.append(mj)
            _progress(ours)
            _progress(mj)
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
