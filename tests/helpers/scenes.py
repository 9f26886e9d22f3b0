"""Small MuJoCo scenes for the renderer's tests (not the real Allegro hand).

``toy_hand_scene`` builds a palm-up "hand": a palm box at (0, 0, 0.5) and four fingers of
hinged box links with capsule tips curling over a free mesh object, plus a camera at the
nominal pose of a :class:`CameraConfig`. Swap in the real hand scene by building an
equivalent :class:`Scene` (model, object body, object geoms, occluder geoms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import torch
import trimesh

from dexhier.render.camera import CameraConfig, look_at_rotation

__all__ = [
    "Scene", "SceneBatch", "finger_joint_ranges", "object_scene", "random_states", "reference_depth",
    "scene_batch", "toy_hand_scene",
]

HAND_BASE = (0.0, 0.0, 0.5)


@dataclass(frozen=True)
class Scene:
    """A MuJoCo model with one object body and its occluder geoms.

    Args:
        model: the compiled MjModel (it has one camera, "depth", at the nominal pose).
        object_body: body id of the object (its pose is what the renderer gets).
        object_geoms: geom ids of the object's visible surface.
        occluder_geoms: geom ids of the hand (boxes/capsules).
    """

    model: mujoco.MjModel
    object_body: int
    object_geoms: tuple[int, ...]
    occluder_geoms: tuple[int, ...]


def _mat_to_quat(mat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(mat, np.float64).reshape(-1))
    return q


def add_camera(body, config: CameraConfig) -> None:
    """Add camera "depth" at the config's nominal pose with the mid-range FOV."""
    pos = torch.tensor(config.position, dtype=torch.float64)
    rot = look_at_rotation(
        pos, torch.tensor(config.lookat, dtype=torch.float64), torch.tensor(config.up, dtype=torch.float64)
    ).numpy()
    hfov = 0.5 * (config.hfov_deg[0] + config.hfov_deg[1])
    fovy = 2.0 * math.degrees(
        math.atan(math.tan(math.radians(hfov) * 0.5) * config.height / config.width)
    )
    body.add_camera(name="depth", pos=list(config.position), quat=_mat_to_quat(rot), fovy=fovy)


def object_scene(object_mesh: trimesh.Trimesh, *, camera: CameraConfig | None = None) -> Scene:
    """A free mesh object at the camera's look-at point and the camera, nothing else (no
    occluders): what a renderer without a hand is compared with. ``qpos``: the free joint (7)."""
    camera = camera or CameraConfig()
    spec = mujoco.MjSpec()
    spec.add_mesh(
        name="object",
        uservert=np.asarray(object_mesh.vertices, np.float32).reshape(-1).tolist(),
        userface=np.asarray(object_mesh.faces, np.int32).reshape(-1).tolist(),
    )
    add_camera(spec.worldbody, camera)
    obj = spec.worldbody.add_body(name="object", pos=list(camera.lookat))
    obj.add_freejoint(name="object_free")
    obj.add_geom(name="object", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object")
    model = spec.compile()
    return Scene(
        model=model,
        object_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object"),
        object_geoms=(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "object"),),
        occluder_geoms=(),
    )


def toy_hand_scene(
    object_mesh: trimesh.Trimesh,
    *,
    camera: CameraConfig | None = None,
    object_pos: tuple[float, float, float] = (0.0, 0.0, 0.565),
) -> Scene:
    """Palm box + 4 fingers (3 hinged box links and a capsule tip each) around a mesh object.

    Joint ``qpos`` layout: the object free joint (7), then 3 curl hinges per finger (12).
    """
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.add_mesh(
        name="object",
        uservert=np.asarray(object_mesh.vertices, np.float32).reshape(-1).tolist(),
        userface=np.asarray(object_mesh.faces, np.int32).reshape(-1).tolist(),
    )
    world = spec.worldbody
    add_camera(world, camera or CameraConfig())
    obj = world.add_body(name="object", pos=list(object_pos))
    obj.add_freejoint(name="object_free")
    obj.add_geom(name="object", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object")
    hand = world.add_body(name="hand", pos=list(HAND_BASE))
    hand.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.045, 0.055, 0.01])
    half_link = 0.017
    for f, ang in enumerate((math.pi / 4, 3 * math.pi / 4, 5 * math.pi / 4, 7 * math.pi / 4)):
        ca, sa = math.cos(ang), math.sin(ang)
        # finger frame: z up, local x points to the hand centre; curl about local y
        frame_rot = np.array([[-ca, sa, 0.0], [-sa, -ca, 0.0], [0.0, 0.0, 1.0]])
        body = hand.add_body(
            name=f"f{f}_0", pos=[0.055 * ca, 0.055 * sa, 0.01], quat=_mat_to_quat(frame_rot)
        )
        for k in range(3):
            body.add_joint(name=f"f{f}_j{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                           range=[-0.2, 1.2])  # fmt: skip
            body.add_geom(name=f"f{f}_l{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                          size=[0.0098, 0.012, half_link], pos=[0, 0, half_link])  # fmt: skip
            body = body.add_body(name=f"f{f}_{k + 1}", pos=[0, 0, 2 * half_link])
        body.add_geom(name=f"f{f}_tip", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.011, 0.008, 0],
                      pos=[0, 0, 0.008])  # fmt: skip
    model = spec.compile()
    occ = [
        g for g in range(model.ngeom)
        if int(model.geom_type[g]) in (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
    ]  # fmt: skip
    gobj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "object")
    return Scene(
        model=model,
        object_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object"),
        object_geoms=(gobj,),
        occluder_geoms=tuple(occ),
    )


def finger_joint_ranges(model: mujoco.MjModel) -> np.ndarray:
    """[nhinge, 2] ranges of the hinge joints, in qpos order after the free joint."""
    hinge = model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
    return np.asarray(model.jnt_range[hinge], np.float64)


@dataclass(frozen=True)
class SceneBatch:
    """Per-world kinematics of a :class:`Scene`, in the layout ``DepthRenderer.render`` takes.

    Args:
        qpos: float64 [N, nq] joint positions.
        geom_xpos: float32 [N, ngeom, 3]; geom_xmat: float32 [N, ngeom, 3, 3].
        obj_pos: float32 [N, 3]; obj_quat: float32 [N, 4] (wxyz).
    """

    qpos: np.ndarray
    geom_xpos: torch.Tensor
    geom_xmat: torch.Tensor
    obj_pos: torch.Tensor
    obj_quat: torch.Tensor


def random_states(
    scene: Scene,
    num_worlds: int,
    *,
    seed: int = 0,
    curl: tuple[float, float] = (-0.1, 0.4),
    pos_std: float = 0.01,
) -> np.ndarray:
    """qpos [N, nq]: random object orientation, object position jitter, finger curls U(curl)."""
    m = scene.model
    rng = np.random.default_rng(seed)
    adr = int(m.jnt_qposadr[m.body_jntadr[scene.object_body]])
    qpos = np.tile(m.qpos0, (num_worlds, 1))
    qpos[:, adr : adr + 3] += rng.normal(0.0, pos_std, (num_worlds, 3))
    quat = rng.normal(size=(num_worlds, 4))
    qpos[:, adr + 3 : adr + 7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    hinge = np.ones(m.nq, dtype=bool)
    hinge[adr : adr + 7] = False
    qpos[:, hinge] = rng.uniform(curl[0], curl[1], (num_worlds, int(hinge.sum())))
    return qpos


def scene_batch(scene: Scene, qpos: np.ndarray) -> SceneBatch:
    """Classic-MuJoCo kinematics of every row of ``qpos``."""
    m = scene.model
    d = mujoco.MjData(m)
    n = qpos.shape[0]
    xpos = np.zeros((n, m.ngeom, 3), np.float32)
    xmat = np.zeros((n, m.ngeom, 3, 3), np.float32)
    op = np.zeros((n, 3), np.float32)
    oq = np.zeros((n, 4), np.float32)
    for w in range(n):
        d.qpos[:] = qpos[w]
        mujoco.mj_kinematics(m, d)
        xpos[w] = d.geom_xpos
        xmat[w] = d.geom_xmat.reshape(-1, 3, 3)
        op[w] = d.xpos[scene.object_body]
        oq[w] = d.xquat[scene.object_body]
    return SceneBatch(qpos, *(torch.from_numpy(a) for a in (xpos, xmat, op, oq)))


def reference_depth(scene: Scene, qpos: np.ndarray, camera) -> np.ndarray:
    """Ray-cast segmented depth [N, H, W] for each world, with that world's camera state.

    ``camera`` is a :class:`~dexhier.render.camera.PinholeCamera` with N worlds.
    """
    from dexhier.render.reference import raycast_depth

    m = scene.model
    d = mujoco.MjData(m)
    cfg = camera.config
    out = np.zeros((qpos.shape[0], cfg.height, cfg.width), np.float32)
    for w in range(qpos.shape[0]):
        d.qpos[:] = qpos[w]
        mujoco.mj_kinematics(m, d)
        out[w] = raycast_depth(
            m, d, cam_pos=camera.pos[w].cpu().numpy(), cam_rot=camera.rot[w].cpu().numpy(),
            intrinsics=camera.intrinsics[w].cpu().numpy(), height=cfg.height, width=cfg.width,
            object_geoms=scene.object_geoms,
        )  # fmt: skip
    return out
