"""The depth benchmark's baselines on the same scene: MuJoCo Warp's BVH ray-cast renderer
(``refit_bvh`` + ``render``, depth only) and ``mujoco.Renderer`` (OpenGL, one world at a time).

``mujoco.Renderer`` runs in a child process (this file run as a script), so that a missing
OpenGL costs only a row saying why, not the benchmark.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np
import warp as wp

from dexhier.benchmarks.depth_setup import (
    ACC_WORLDS,
    CAMERA,
    fix_camera,
    free_memory,
    load_scene,
    time_call,
)
from dexhier.envs.scene import VARIANT_FIELDS, Scene
from dexhier.render import depth_metrics

GEOM_FIELDS = tuple(name for name, kind in VARIANT_FIELDS if kind == "geom")
GL_BACKENDS = ("egl", "osmesa", "glfw")


def mjwarp_model(scene: Scene, device: str):
    """MuJoCo Warp model with the object geom's fields batched per variant (world w: row w % V)."""
    import mujoco_warp as mjw

    V, g = scene.num_variants, scene.object_geoms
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
        free_memory(device)
        # accuracy: a small context with segmentation, first worlds only (same batched model)
        k = min(ACC_WORLDS, n)
        d = _mjwarp_data(scene, kin, k, cam_pos, cam_rot, device)
        rc = mjw.create_render_context(scene.mjm, nworld=k, cam_res=(res, res), render_rgb=False,
                                       render_depth=True, render_seg=True, cam_active=[CAMERA])  # fmt: skip
        mjw.refit_bvh(m, d, rc)
        mjw.render(m, d, rc)
        depth = rc.depth_data.numpy().reshape(k, res, res)
        seg = rc.seg_data.numpy().reshape(k, res, res, 2)
    obj = np.isin(seg[..., 0], scene.object_geoms) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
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
        obj = np.isin(seg[..., 0], scene.object_geoms) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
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
                p = subprocess.run([sys.executable, "-m", "dexhier.benchmarks.depth_baselines", path], env=env,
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


if __name__ == "__main__":
    _mujoco_renderer_child(sys.argv[1])
