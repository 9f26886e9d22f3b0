"""A rollout GIF of one world: the true object pose beside the estimated one.

Per control step the frame shows, in the world frame, the object's frame axes at the true pose
(solid) and at the estimated pose (dashed), the fingertip positions (black dots), the goal
orientation's axes (dotted, drawn at a fixed spot above the object), and the rotation
distances d(true, goal) and d(estimate, true) with the position error of the estimate.
Axis colours: x red, y green, z blue. The episode auto-resets if the object drops.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm.auto import tqdm

from dexhier.modules import keys
from dexhier.modules.rotations import quat_distance, quat_to_matrix
from stages.contenders import Contender
from stages.evaluation import with_goal
from stages.hierarchy import hierarchy_env

AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")


@dataclass(frozen=True)
class VideoConfig:
    """The rollout video.

    Args:
        enabled: write ``rollout.gif``.
        contender: a hierarchical contender that estimates the pose (``hierarchy/estimate``
            or ``heuristic/estimate``).
        protocol: goal protocol (so3 | single | multi).
        steps: control steps (= frames).
        fps: frames per second of the GIF.
        dpi: resolution of the frames.
        size: figure side (inches).
        axis_length: drawn length of the frame axes (m).
        view_radius: half-width of the plotted cube around the first object position (m).
        progress: tqdm bars over the rollout and the drawing.
    """

    enabled: bool = True
    contender: str = "hierarchy/estimate"
    protocol: str = "so3"
    steps: int = 60
    fps: int = 10
    dpi: int = 80
    size: float = 4.0
    axis_length: float = 0.04
    view_radius: float = 0.1
    progress: bool = True

    def __post_init__(self) -> None:
        if self.steps < 1 or self.fps < 1 or self.dpi < 10:
            raise ValueError("video.steps and video.fps must be >= 1 and video.dpi >= 10")


@dataclass(frozen=True)
class Frame:
    """What one frame draws (world frame, metres, wxyz quaternions)."""

    step: int
    true_pos: torch.Tensor
    true_quat: torch.Tensor
    est_pos: torch.Tensor
    est_quat: torch.Tensor
    goal_quat: torch.Tensor
    fingertips: torch.Tensor  # [4, 3]


@torch.no_grad()
def record_rollout(contender: Contender, env_options: Mapping, cfg: VideoConfig, *, device, seed: int) -> list[Frame]:
    """Run ``contender`` in one world for ``cfg.steps`` steps and keep what the frames draw."""
    policy = contender.module
    if contender.skill_spec is None or getattr(policy, "estimator", None) is None:
        raise ValueError(f"video.contender={contender.name!r}: the video needs a hierarchical policy with an "
                         "estimator (hierarchy/estimate or heuristic/estimate)")
    env = hierarchy_env(with_goal(env_options, cfg.protocol, 1), policy=policy, skill_spec=contender.skill_spec,
                        device=device, seed=seed)  # fmt: skip
    env.set_seed(seed)
    base = env.base_env
    tips = torch.as_tensor(base.scene.fingertip_sites, device=base.sim.data.site_xpos.device)
    frames = []
    try:
        td = env.reset()
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            for step in tqdm(range(cfg.steps), desc="video rollout", disable=not cfg.progress):
                td = policy(td)
                frames.append(Frame(
                    step, td.get(keys.OBJECT_POS)[0].cpu(), td.get(keys.OBJECT_QUAT)[0].cpu(),
                    td.get(keys.ESTIMATE_POS)[0].cpu(), td.get(keys.ESTIMATE_QUAT)[0].cpu(),
                    td.get(keys.GOAL_QUAT)[0].cpu(), base.sim.data.site_xpos[0, tips].clone().cpu(),
                ))  # fmt: skip
                _, td = env.step_and_maybe_reset(td)
    finally:
        env.close()
    return frames


def _draw_axes(ax, origin: torch.Tensor, quat: torch.Tensor, length: float, **style) -> None:
    rot = quat_to_matrix(quat)
    for k, colour in enumerate(AXIS_COLOURS):
        end = origin + length * rot[:, k]
        ax.plot(*[[float(origin[i]), float(end[i])] for i in range(3)], color=colour, **style)


def draw_frame(ax, frame: Frame, centre: torch.Tensor, cfg: VideoConfig) -> None:
    """One frame on the 3-D axes ``ax`` (cleared first)."""
    ax.cla()
    _draw_axes(ax, frame.true_pos, frame.true_quat, cfg.axis_length, linestyle="-", linewidth=2.5)
    _draw_axes(ax, frame.est_pos, frame.est_quat, cfg.axis_length, linestyle="--", linewidth=1.5)
    goal_at = centre + torch.tensor([0.0, 0.0, 0.6 * cfg.view_radius])
    _draw_axes(ax, goal_at, frame.goal_quat, 0.6 * cfg.axis_length, linestyle=":", linewidth=2.0)
    ax.text(*goal_at.tolist(), "goal", fontsize=7)
    tips = frame.fingertips
    ax.scatter(tips[:, 0], tips[:, 1], tips[:, 2], color="black", s=12)
    r = cfg.view_radius
    ax.set_xlim(float(centre[0]) - r, float(centre[0]) + r)
    ax.set_ylim(float(centre[1]) - r, float(centre[1]) + r)
    ax.set_zlim(float(centre[2]) - r, float(centre[2]) + r)
    ax.set_xlabel("x"), ax.set_ylabel("y"), ax.set_zlabel("z")
    d_goal = float(quat_distance(frame.true_quat, frame.goal_quat))
    d_est = float(quat_distance(frame.est_quat, frame.true_quat))
    d_pos = 1000 * float((frame.est_pos - frame.true_pos).norm())
    ax.set_title(f"step {frame.step}: d(true, goal) {d_goal:.2f} rad\n"
                 f"d(est, true) {d_est:.2f} rad, |Δp| {d_pos:.1f} mm   (solid true, dashed est.)", fontsize=8)  # fmt: skip


def write_gif(plt, frames: list[Frame], path: Path, cfg: VideoConfig) -> Path:
    """Draw ``frames`` into the GIF ``path`` with matplotlib's ``PillowWriter``."""
    from matplotlib.animation import PillowWriter

    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(cfg.size, cfg.size))
    ax = fig.add_subplot(projection="3d")
    centre = frames[0].true_pos
    writer = PillowWriter(fps=cfg.fps)
    try:
        with writer.saving(fig, str(path), dpi=cfg.dpi):
            for frame in tqdm(frames, desc="video frames", disable=not cfg.progress):
                draw_frame(ax, frame, centre, cfg)
                writer.grab_frame()
    finally:
        plt.close(fig)
    return path
