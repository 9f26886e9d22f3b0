"""The depth benchmark's shared set-up: the hand + object scene, grasp states, the fixed camera,
the ray-cast reference, the surfel samples, and CUDA-graph timing of one render call.

Used by ``depth_throughput.py`` (our renderer) and ``depth_baselines.py`` (MuJoCo's renderers).
"""

from __future__ import annotations

import dataclasses
import gc

import mujoco
import numpy as np
import torch
import warp as wp

from dexhier.benchmarks.common import time_per_call
from dexhier.envs.config import HORA_DEPTH_CAMERA
from dexhier.envs.grasp_cache import DEFAULT_CACHE, GraspCache, check_covers, set_grasp_qpos
from dexhier.envs.scene import Scene, SceneConfig, build_scene
from dexhier.render import CameraConfig, PinholeCamera, raycast_depth, sample_surface_points

ACC_WORLDS = 8  # accuracy is measured on the first worlds (variants 0-7: the convex cylinders)
CAMERA = "depth"  # the model camera that MuJoCo's renderers look through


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
                               width=cfg.width, object_geoms=scene.object_geoms)
    scene.use_variant(0)
    return out


def make_samples(scene: Scene, points: int) -> list:
    """Surface samples of each variant's render mesh, seeded as the env seeds them."""
    return [sample_surface_points(scene.assets[v.object_name].scaled(v.scale)[0], points, seed=k)
            for k, v in enumerate(scene.variants)]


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


def free_memory(device: str) -> None:
    """Drops dead arrays and returns cached CUDA memory before the next row allocates."""
    gc.collect()
    if device.startswith("cuda"):
        wp.synchronize_device(device)
        torch.cuda.empty_cache()
