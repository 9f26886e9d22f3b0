"""The depth benchmark's pieces on tiny sizes: same camera everywhere, per-world variants, rows."""

from __future__ import annotations

import json
import sys

import mujoco
import numpy as np
import pytest
import torch

import dexhier.benchmarks.depth_baselines as BL
import dexhier.benchmarks.depth_setup as S
import dexhier.benchmarks.depth_throughput as B
from dexhier.render import PinholeCamera, depth_metrics

OBJECTS = ("cylinder_tall", "tennis_ball")  # 6 variants; cylinders first (convex: hull == mesh)
N, RES = 6, 32


@pytest.fixture(scope="module")
def setup():
    scene = S.load_scene(OBJECTS)
    qpos, variant = S.grasp_states(scene, N)
    kin = S.kinematics(scene, qpos, variant)
    cam = PinholeCamera(S.bench_camera(RES), 1)
    pos, rot, fovy = S.camera_pose(cam)
    S.fix_camera(scene.mjm, pos, rot, fovy)
    ref = S.reference(scene, qpos, variant, cam)
    return scene, qpos, variant, kin, cam, ref


def test_camera_and_states(setup):
    scene, qpos, variant, kin, cam, ref = setup
    assert list(variant) == [w % scene.num_variants for w in range(N)]
    d = mujoco.MjData(scene.mjm)
    d.qpos[:] = qpos[0]
    mujoco.mj_forward(scene.mjm, d)  # the fixed camera lands where our camera is
    np.testing.assert_allclose(d.cam_xpos[0], cam.pos[0].numpy(), atol=1e-6)
    np.testing.assert_allclose(d.cam_xmat[0].reshape(3, 3), cam.rot[0].numpy(), atol=1e-6)
    np.testing.assert_allclose(kin["obj_pos"], qpos[:, scene.object_qpos:scene.object_qpos + 3], atol=1e-6)
    assert (ref > 0).sum(axis=(1, 2)).min() > 20, "every world should see its object"
    # the scene's model is back on variant 0 after the per-world passes
    assert np.array_equal(scene.mjm.geom_dataid[scene.object_geoms], scene.variant_rows["geom_dataid"][0])


def test_renderers_match_reference(setup):
    scene, qpos, variant, kin, cam, ref = setup
    samples = S.make_samples(scene, 256)
    kin_t = {k: torch.from_numpy(v) for k, v in kin.items()}
    var_t = torch.as_tensor(variant, dtype=torch.int32)
    sec, depth = B.bench_ours(scene, samples, S.bench_camera(RES), kin_t, var_t, N, "cpu", (0, 1, 1))
    assert sec > 0 and depth.shape == (N, RES, RES)
    m = BL.mjwarp_model(scene, "cpu")
    msec, mdepth = BL.bench_mjwarp(scene, m, kin, N, RES, *S.camera_pose(cam)[:2], "cpu", (0, 1, 1))
    assert msec > 0 and mdepth.shape == (N, RES, RES)
    for w in range(N):  # per world: a wrong variant (cylinder vs ball) or a clipped rim would show
        assert depth_metrics(mdepth[w], ref[w])["iou"] >= 0.98, w
        assert depth_metrics(depth[w], ref[w])["iou"] >= 0.85, w


def test_main_writes_rows(tmp_path, monkeypatch):
    argv = ["depth_throughput.py", "--device", "cpu", "--worlds", "4", "--resolutions", "24",
            "--objects", *OBJECTS, "--points", "128", "--skip-mujoco", "--out", str(tmp_path)]
    monkeypatch.setattr(sys, "argv", argv)
    B.main()
    (path,) = tmp_path.glob("depth_throughput-cpu-*.json")
    doc = json.loads(path.read_text())
    # the result convention's keys, and the process's float32 matmul precision beside them
    assert set(doc) == {"benchmark", "device", "git", "date", "rows", "float32_matmul_precision"}
    assert doc["benchmark"] == "depth_throughput"
    rows = {r["renderer"]: r for r in doc["rows"]}
    assert set(rows) == {"dexhier_surfel", "mjwarp_bvh"}
    for r in rows.values():
        assert list(r) == list(B.ROW_KEYS) and r["images_per_s"] > 0 and r["iou"] > 0.85
    assert rows["dexhier_surfel"]["speedup_vs_mjwarp"] == pytest.approx(
        rows["dexhier_surfel"]["images_per_s"] / rows["mjwarp_bvh"]["images_per_s"])


@pytest.mark.gpu
def test_cuda_graph_timing(setup):
    scene, qpos, variant, kin, cam, ref = setup
    dev = "cuda:0"
    kin_t = {k: torch.from_numpy(v).to(dev) for k, v in kin.items()}
    var_t = torch.as_tensor(variant, dtype=torch.int32, device=dev)
    _, depth = B.bench_ours(scene, S.make_samples(scene, 256), S.bench_camera(RES), kin_t, var_t, N, dev, (1, 2, 2))
    _, mdepth = BL.bench_mjwarp(scene, BL.mjwarp_model(scene, dev), kin, N, RES, *S.camera_pose(cam)[:2], dev, (1, 2, 2))
    assert depth_metrics(depth, ref)["iou"] >= 0.9
    assert depth_metrics(mdepth, ref)["iou"] >= 0.95


def test_mujoco_renderer_child(setup):
    scene, qpos, variant, kin, cam, ref = setup
    pos, rot, fovy = S.camera_pose(cam)
    job = {"objects": np.array(OBJECTS), "resolutions": np.array([RES]), "qpos": qpos[:3], "variant": variant[:3],
           f"cam_pos_{RES}": pos, f"cam_rot_{RES}": rot, f"cam_fovy_{RES}": fovy, f"ref_{RES}": ref[:3]}
    out, how = BL.bench_mujoco_renderer(job, timeout=120.0)
    if out is None:  # no OpenGL here: the row says why instead of failing the run
        assert how
        pytest.skip(f"mujoco.Renderer unavailable: {how}")
    assert out[RES]["sec"] > 0 and out[RES]["iou"] >= 0.95, out
