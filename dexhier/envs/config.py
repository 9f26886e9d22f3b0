"""Configuration shared by the in-hand TorchRL environments."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dexhier.envs.randomization import RandomizationConfig
from dexhier.envs.scene import SceneConfig
from dexhier.render import CameraConfig, DepthNoiseConfig, DepthRendererConfig

# The canonical grasp (sim = hardware joint order) and where the object is released into it.
# Found by a cross-entropy search that maximised the grasp-cache acceptance rate (HORA's checks,
# with the 0.25 joint noise, random orientations, tennis ball / cylinder / apple).
CANONICAL_POSE = (0.03, 0.88, 0.83, 0.26, 0.02, 1.08, 0.45, 0.71, 0.36, 0.91, 0.68, 1.28,
                  1.02, 0.47, 1.40, 0.47)
HAND_CENTRE = (-0.032, 0.024, 0.574)


def _hora_crop_hfov(hfov_deg: float, crop: float = 0.5) -> float:
    """Horizontal FOV of a centre crop keeping ``crop`` of the image width."""
    return math.degrees(2.0 * math.atan(crop * math.tan(math.radians(hfov_deg) / 2.0)))


# HORA's depth camera: 80 px wide with a horizontal FOV of U(70°, 76°), centre-cropped to 40 px.
# We render the crop directly (64×64 by default), so its FOV is that of half the sensor width,
# and aim it at the grasp (our objects sit lower in the hand than HORA's look-at point).
HORA_DEPTH_CAMERA = CameraConfig(lookat=HAND_CENTRE, hfov_deg=(_hora_crop_hfov(70.0), _hora_crop_hfov(76.0)))


@dataclass(frozen=True)
class InHandConfig:
    """Everything an in-hand env needs besides its task.

    Args:
        num_worlds: parallel worlds (the env's batch size).
        device: "cpu" or "cuda[:k]".
        scene: objects, solver, hand parameters.
        randomization: physics randomization and pushes (re-drawn per world at each reset).
        grasp_cache: path of a grasp cache (``.npz``), "default" for the shipped caches, or
            None to start every episode from ``CANONICAL_POSE`` with the object dropped in
            (used to generate grasps).
        episode_length: control steps before truncation (400 = 20 s at 20 Hz).
        stagger_episodes: a full reset (every world) starts each world's step counter at a
            uniform random step in [0, episode_length), so the worlds' first episodes end at
            different times and a batch of a few steps sees every phase of an episode, not
            the same one in every world. For training; evaluation leaves it off, so that
            every first episode has the full length.
        action_scale: targets move by ``action * action_scale`` per step (HORA: 1/24).
        joint_noise: half-width of the uniform noise on observed joint positions (rad), as HORA
            (U(−0.02, 0.02) in training; its evaluation uses 0.005).
        object_pos_noise / object_rot_noise: σ of the noise on ``object_pos_obs`` (m) and on
            ``object_quat_obs`` (rad, a random rotation vector per step).
        drop_height: an episode terminates when the object's centre falls below this world
            height (m). The palm's surface is at z ≈ 0.511 and no object's centre gets within
            1 cm of it while resting there, so the default ends an episode only when the object
            has fallen off the hand. A height check is HORA's only termination: an object that
            slipped onto the palm plays on and may be picked up again.
        drop_depth: optional extra check, off by default: terminate when the object is this far
            below its height at the episode start (m).
        drop_radius: optional extra check, off by default: terminate when the object is farther
            than this from the hand centre in the horizontal plane (m).
        max_object_speed: a world whose object moves faster than this (m/s) counts as a physics
            fault and is reset, like a NaN; no in-hand motion, push or fall out of the hand
            comes near it (an object falling off the palm leaves the episode at ~1 m/s). None
            turns the check off.
        nconmax / njmax: MuJoCo Warp contact and constraint capacity per world; None: the
            scene's default (``dexhier.envs.sim.default_capacity``: more for a convex
            decomposition).
        use_graph: capture reset and step as CUDA graphs (default: on CUDA).
        first_world: index of this env's first world among the worlds of a run that several
            envs share (a data-parallel rank's share of them; ``SimConfig.first_world``): the
            shares together hold the object variants that one env of all the worlds would.
        seed: seed of the env's generator (grasps, randomization, noise, tasks).
        depth: render segmented object depth every step (adds the ``depth`` key).
        depth_renderer: camera and renderer options (64×64, HORA's camera by default).
        depth_noise: the depth noise model (all terms off by default).
        depth_points: surface samples per object variant for the renderer.
    """

    num_worlds: int = 16
    device: str = "cpu"
    scene: SceneConfig = field(default_factory=SceneConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    grasp_cache: str | None = "default"
    episode_length: int = 400
    stagger_episodes: bool = False
    action_scale: float = 1.0 / 24.0
    joint_noise: float = 0.02
    object_pos_noise: float = 0.0
    object_rot_noise: float = 0.0
    drop_height: float = 0.52
    drop_depth: float | None = None
    drop_radius: float | None = None
    max_object_speed: float | None = 5.0
    nconmax: int | None = None
    njmax: int | None = None
    use_graph: bool | None = None
    first_world: int = 0
    seed: int = 0
    depth: bool = False
    depth_renderer: DepthRendererConfig = field(default_factory=lambda: DepthRendererConfig(camera=HORA_DEPTH_CAMERA))
    depth_noise: DepthNoiseConfig = field(default_factory=DepthNoiseConfig)
    depth_points: int = 1024

    def __post_init__(self) -> None:
        if self.num_worlds < 1:
            raise ValueError(f"num_worlds must be >= 1, got {self.num_worlds}")
        if self.first_world < 0:
            raise ValueError(f"first_world must be >= 0, got {self.first_world}")
        if self.episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {self.episode_length}")
        if self.action_scale <= 0:
            raise ValueError(f"action_scale must be > 0, got {self.action_scale}")
        for name in ("joint_noise", "object_pos_noise", "object_rot_noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("drop_radius", "drop_depth", "max_object_speed"):
            if getattr(self, name) is not None and getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, or None to leave that check out; got {getattr(self, name)}")
        if self.depth_points < 16:
            raise ValueError(f"depth_points must be >= 16, got {self.depth_points}")
        if self.drop_height >= self.scene.hand.base_pos[2] + 0.2:
            raise ValueError(f"drop_height {self.drop_height} is above the hand; every episode would end at once")
