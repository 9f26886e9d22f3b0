"""The Allegro Hand v4 (right), built in code with ``mujoco.MjSpec``.

Joint order (simulation = hardware order of the Allegro driver): index 0-3, middle 4-7,
ring 8-11, thumb 12-15; within a finger, base (abduction) to tip. MuJoCo orders qpos by a
depth-first walk of the body tree, so the fingers are added in that order and the sim order
equals the hardware order; ``SIM_TO_HARDWARE`` / ``HARDWARE_TO_SIM`` make that explicit and
are what a deployment script should use (tests check they are inverse permutations).

The palm frame has the fingers along +z and the palm face towards +x; the hand is mounted
palm-up (palm +x -> world +z, fingers -> world -x) at ``HandConfig.base_pos``. Gravity acts
on the object only (every hand body has ``gravcomp = 1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

FINGERS = ("index", "middle", "ring", "thumb")
NUM_JOINTS = 16
JOINT_NAMES = tuple(f"joint_{i}" for i in range(NUM_JOINTS))
SIM_TO_HARDWARE = np.arange(NUM_JOINTS)  # hardware index of each sim joint
HARDWARE_TO_SIM = np.argsort(SIM_TO_HARDWARE)

# Joint limits of the Allegro hand (rad), per finger joint j0..j3.
_FINGER_RANGES = ((-0.47, 0.47), (-0.196, 1.61), (-0.174, 1.709), (-0.227, 1.618))
_THUMB_RANGES = ((0.263, 1.396), (-0.105, 1.163), (-0.189, 1.644), (-0.162, 1.719))
JOINT_RANGES = np.array(_FINGER_RANGES * 3 + _THUMB_RANGES, dtype=np.float64)

_FINGER_BASES = {  # position in the palm frame, rotation about palm x (deg)
    "index": ((0.0, 0.0435, -0.001542), -5.0),
    "middle": ((0.0, 0.0, 0.0007), 0.0),
    "ring": ((0.0, -0.0435, -0.001542), 5.0),
}
_FINGER_LINKS = (0.0164, 0.054, 0.0384)  # j0->j1, j1->j2, j2->j3 along z
FINGER_TIP = 0.0267  # j3 -> fingertip along z
_THUMB_BASE_POS = (-0.0182, 0.019333, -0.045987)
_THUMB_BASE_QUAT = (0.477714, -0.521334, -0.521334, -0.477714)
_THUMB_OFFSETS = ((-0.027, 0.005, 0.0399), (0.0, 0.0, 0.0177), (0.0, 0.0, 0.0514))
THUMB_TIP = 0.0423
_THUMB_AXES = ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))
_FINGER_AXES = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))
# Link masses (kg) close to the Allegro URDF: base link, proximal, medial, distal + tip.
_FINGER_MASSES = (0.0119, 0.065, 0.0355, 0.0264)
_THUMB_MASSES = (0.0176, 0.0119, 0.038, 0.0388)

PALM_HALF = (0.0204, 0.0565, 0.0475)
PALM_POS = (-0.0093, 0.0, -0.0475)
LINK_HALF_WIDTH = (0.0098, 0.01375)
TIP_RADIUS = 0.012
TIP_HALF_LENGTH = {"finger": 0.01, "thumb": 0.008}

# Palm-up mount: rotation of -90 deg about world y maps palm +x -> world +z.
PALM_UP_QUAT = (math.cos(-math.pi / 4), 0.0, math.sin(-math.pi / 4), 0.0)

HAND_CONTYPE = 1
HAND_CONAFFINITY = 1


@dataclass(frozen=True)
class HandConfig:
    """Physical parameters of the simulated hand (HORA's values by default).

    Args:
        kp: position gain of every joint actuator (N·m/rad).
        kd: velocity gain (N·m·s/rad).
        torque_limit: actuator force range ±torque_limit (N·m).
        joint_friction: dry friction (frictionloss) of every joint (N·m).
        armature: rotor inertia added to every joint (kg·m²).
        base_pos: world position of the palm frame origin (m).
        self_collision: whether finger links collide with each other and the palm.
    """

    kp: float = 3.0
    kd: float = 0.1
    torque_limit: float = 0.5
    joint_friction: float = 0.01
    armature: float = 0.001
    base_pos: tuple[float, float, float] = (0.0, 0.0, 0.5)
    self_collision: bool = True

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "torque_limit", "armature"):
            if getattr(self, name) <= 0:
                raise ValueError(f"HandConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.joint_friction < 0:
            raise ValueError(f"HandConfig.joint_friction must be >= 0, got {self.joint_friction}")
        if len(self.base_pos) != 3:
            raise ValueError(f"HandConfig.base_pos must have 3 entries, got {self.base_pos}")


def _quat_about_x(deg: float) -> list[float]:
    half = math.radians(deg) / 2.0
    return [math.cos(half), math.sin(half), 0.0, 0.0]


def _add_link_box(body: mujoco.MjsBody, to: tuple[float, float, float], mass: float) -> None:
    # Placed explicitly: MuJoCo's box ``fromto`` makes the cross-section square (it overwrites
    # size[1] with size[0]), and the Allegro links are 0.0098 × 0.01375 half-widths.
    to = np.asarray(to, dtype=np.float64)
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, to / np.linalg.norm(to))
    body.add_geom(
        name=f"{body.name}_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[LINK_HALF_WIDTH[0], LINK_HALF_WIDTH[1], 0.5 * float(np.linalg.norm(to))],
        pos=(0.5 * to).tolist(),
        quat=quat.tolist(),
        mass=mass,
        contype=HAND_CONTYPE,
        conaffinity=HAND_CONAFFINITY,
        rgba=[0.2, 0.2, 0.2, 1.0],
    )


def _add_tip(body: mujoco.MjsBody, finger: str, tip: float, half_length: float, mass: float):
    # The capsule's far cap ends at the fingertip point, where the tip site sits.
    body.add_geom(
        name=f"{finger}_tip",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[TIP_RADIUS, half_length, 0.0],
        pos=[0.0, 0.0, tip - half_length - TIP_RADIUS],
        mass=mass,
        contype=HAND_CONTYPE,
        conaffinity=HAND_CONAFFINITY,
        rgba=[0.9, 0.9, 0.9, 1.0],
    )
    body.add_site(name=f"{finger}_tip", pos=[0.0, 0.0, tip], size=[0.003, 0, 0])


def _add_joint(body: mujoco.MjsBody, index: int, axis, cfg: HandConfig) -> None:
    lo, hi = JOINT_RANGES[index]
    body.add_joint(
        name=JOINT_NAMES[index],
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=list(axis),
        range=[lo, hi],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        frictionloss=cfg.joint_friction,
        armature=cfg.armature,
    )


def _add_chain(parent, finger: str, first_joint: int, pos, quat, offsets, axes, masses, tip,
               tip_half, cfg: HandConfig) -> list[str]:
    """Adds one 4-joint chain; returns its body names from base to distal."""
    names = []
    body = parent.add_body(name=f"{finger}_link0", pos=list(pos), quat=list(quat))
    for k in range(4):
        body.gravcomp = 1.0
        _add_joint(body, first_joint + k, axes[k], cfg)
        names.append(body.name)
        if k < 3:
            _add_link_box(body, offsets[k], masses[k])
            body = body.add_body(name=f"{finger}_link{k + 1}", pos=list(offsets[k]))
        else:
            _add_link_box(body, (0.0, 0.0, tip - TIP_RADIUS), 0.25 * masses[k])
            _add_tip(body, finger, tip, tip_half, 0.75 * masses[k])
    return names


def add_allegro_hand(spec: mujoco.MjSpec, cfg: HandConfig | None = None) -> None:
    """Adds the palm-up Allegro hand, its 16 position actuators and exclusions to ``spec``."""
    cfg = cfg or HandConfig()
    spec.compiler.degree = False  # every angle here is in radians
    palm = spec.worldbody.add_body(name="palm", pos=list(cfg.base_pos), quat=list(PALM_UP_QUAT))
    palm.gravcomp = 1.0
    palm.add_geom(
        name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PALM_HALF), pos=list(PALM_POS),
        mass=0.4, contype=HAND_CONTYPE, conaffinity=HAND_CONAFFINITY, rgba=[0.2, 0.2, 0.2, 1],
    )
    chains = {}
    for i, finger in enumerate(("index", "middle", "ring")):
        pos, deg = _FINGER_BASES[finger]
        offsets = [(0.0, 0.0, length) for length in _FINGER_LINKS]
        chains[finger] = _add_chain(
            palm, finger, 4 * i, pos, _quat_about_x(deg), offsets, _FINGER_AXES,
            _FINGER_MASSES, FINGER_TIP, TIP_HALF_LENGTH["finger"], cfg,
        )
    chains["thumb"] = _add_chain(
        palm, "thumb", 12, _THUMB_BASE_POS, _THUMB_BASE_QUAT, _THUMB_OFFSETS, _THUMB_AXES,
        _THUMB_MASSES, THUMB_TIP, TIP_HALF_LENGTH["thumb"], cfg,
    )
    # The finger bases sit inside the palm box; their contacts would be spurious.
    for finger, bodies in chains.items():
        n_excl = 2 if finger == "thumb" else 1
        for body in bodies[:n_excl]:
            spec.add_exclude(bodyname1="palm", bodyname2=body)
    if not cfg.self_collision:
        names = ["palm"] + [b for chain in chains.values() for b in chain]
        for a in range(len(names)):
            for b in range(a + 1, len(names)):
                spec.add_exclude(bodyname1=names[a], bodyname2=names[b])
    for j in range(NUM_JOINTS):
        lo, hi = JOINT_RANGES[j]
        act = spec.add_actuator(name=f"act_{j}", target=JOINT_NAMES[j])
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=cfg.kp, kv=cfg.kd)
        act.ctrlrange = [lo, hi]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-cfg.torque_limit, cfg.torque_limit]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def fingertip_site_names() -> tuple[str, ...]:
    """Site names of the four fingertips, in FINGERS order."""
    return tuple(f"{f}_tip" for f in FINGERS)


def hand_only_model(cfg: HandConfig | None = None, *, timestep: float = 1.0 / 120.0):
    """A compiled model of the hand alone (for tests and kinematics)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    add_allegro_hand(spec, cfg)
    return spec.compile()
