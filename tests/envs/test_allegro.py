"""The Allegro hand model: joint order and limits, PD actuation, kinematics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexhier.envs.allegro import (
    FINGER_TIP,
    HARDWARE_TO_SIM,
    JOINT_NAMES,
    JOINT_RANGES,
    SIM_TO_HARDWARE,
    THUMB_TIP,
    HandConfig,
    fingertip_site_names,
    hand_only_model,
)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    m = hand_only_model()
    m.opt.gravity[:] = 0.0
    return m


def test_joint_names_order_and_limits(model):
    assert model.nq == model.nv == model.nu == 16
    assert tuple(model.joint(i).name for i in range(16)) == JOINT_NAMES
    np.testing.assert_allclose(model.jnt_range, JOINT_RANGES, atol=1e-12)  # radians, not degrees
    np.testing.assert_allclose(model.jnt_range[1], (-0.196, 1.61))
    np.testing.assert_allclose(model.jnt_range[12], (0.263, 1.396))
    for j in range(16):
        assert model.actuator_trnid[j, 0] == j
        np.testing.assert_allclose(model.actuator_ctrlrange[j], JOINT_RANGES[j])
    np.testing.assert_allclose(model.dof_frictionloss, 0.01)
    np.testing.assert_allclose(model.dof_armature, 0.001)


def test_hardware_mapping_is_a_permutation():
    assert sorted(SIM_TO_HARDWARE.tolist()) == list(range(16))
    np.testing.assert_array_equal(SIM_TO_HARDWARE[HARDWARE_TO_SIM], np.arange(16))
    np.testing.assert_array_equal(HARDWARE_TO_SIM[SIM_TO_HARDWARE], np.arange(16))


def test_pd_force_law_and_saturation(model):
    d = mujoco.MjData(model)
    q = np.clip(np.zeros(16), JOINT_RANGES[:, 0], JOINT_RANGES[:, 1]) + 0.05
    d.qpos[:] = q
    d.qvel[:] = np.linspace(-1.0, 1.0, 16)
    d.ctrl[:] = q + 0.1  # 3 * 0.1 = 0.3 N·m, inside the 0.5 N·m range
    mujoco.mj_forward(model, d)
    expected = 3.0 * 0.1 - 0.1 * d.qvel
    np.testing.assert_allclose(d.actuator_force, expected, rtol=1e-9, atol=1e-12)
    d.ctrl[:] = np.clip(q + 1.0, JOINT_RANGES[:, 0], JOINT_RANGES[:, 1])
    d.qvel[:] = 0.0
    mujoco.mj_forward(model, d)
    big = 3.0 * (d.ctrl - q) > 0.5
    np.testing.assert_allclose(d.actuator_force[big], 0.5)


def test_pd_step_response_settles_at_target(model):
    """A 0.2 rad step settles within the friction-limited error (0.01 / Kp) in 1 s."""
    d = mujoco.MjData(model)
    q0 = np.clip(np.full(16, 0.2), JOINT_RANGES[:, 0], JOINT_RANGES[:, 1] - 0.2)
    d.qpos[:] = q0
    d.ctrl[:] = q0 + 0.2
    for _ in range(120):
        mujoco.mj_step(model, d)
    err = np.abs(d.qpos - d.ctrl)
    assert err.max() < 0.01 / 3.0 + 2e-3, err
    assert np.abs(d.qvel).max() < 0.05


def test_pd_gains_follow_config():
    m = hand_only_model(HandConfig(kp=2.0, kd=0.2, torque_limit=0.3))
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 2.0)
    np.testing.assert_allclose(m.actuator_biasprm[:, 1:3], np.tile([-2.0, -0.2], (16, 1)))
    np.testing.assert_allclose(m.actuator_forcerange, np.tile([-0.3, 0.3], (16, 1)))


def test_fingertips_at_zero_pose_match_link_lengths(model):
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    base = d.body("palm").xpos
    fingers = 0.0164 + 0.054 + 0.0384 + FINGER_TIP
    for name in ("index_tip", "middle_tip", "ring_tip"):
        tip = d.site(name).xpos - base
        base_off = {"index_tip": (0, 0.0435, -0.001542), "middle_tip": (0, 0, 0.0007), "ring_tip": (0, -0.0435, -0.001542)}[name]
        link_base = d.body(name.replace("_tip", "_link0")).xpos - base
        np.testing.assert_allclose(np.linalg.norm(tip - link_base), fingers, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(link_base), np.linalg.norm(base_off), atol=1e-9)
        assert tip[0] < -0.13  # pointing away from the palm along -x
    thumb_tip = d.site("thumb_tip").xpos - d.body("thumb_link1").xpos
    np.testing.assert_allclose(np.linalg.norm(thumb_tip), 0.0177 + 0.0514 + THUMB_TIP, atol=1e-9)
    assert len(fingertip_site_names()) == 4


def test_palm_up_and_palm_base_exclusions(model):
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    palm_normal = d.body("palm").xmat.reshape(3, 3)[:, 0]
    np.testing.assert_allclose(palm_normal, [0, 0, 1], atol=1e-9)
    excluded = {(model.body(b1).name, model.body(b2).name) for b1, b2 in
                ((e >> 16, e & 0xFFFF) for e in model.exclude_signature)}
    for finger in ("index", "middle", "ring", "thumb"):
        assert ("palm", f"{finger}_link0") in excluded or (f"{finger}_link0", "palm") in excluded


def test_collision_geometry_matches_the_design(model):
    boxes = [g for g in range(model.ngeom) if model.geom(g).name.endswith("_box")]
    assert len(boxes) == 16
    for g in boxes:
        np.testing.assert_allclose(model.geom_size[g, :2], (0.0098, 0.01375))  # not squared off
    np.testing.assert_allclose(model.geom("palm").size, (0.0204, 0.0565, 0.0475))
    np.testing.assert_allclose(model.geom("index_link1_box").size[2], 0.054 / 2)
    for name, half in (("index_tip", 0.01), ("thumb_tip", 0.008)):
        np.testing.assert_allclose(model.geom(name).size[:2], (0.012, half))
