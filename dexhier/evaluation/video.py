"""The rollout video of ``evaluate``: one world of a hierarchical contender, rendered.

Each frame shows the hand and the object as simulated (MuJoCo's renderer, through
``dexhier.envs.video``), the goal orientation as a translucent ghost of the object, the
estimated pose as a second ghost, the axis the planner chose (STOP in words), and a text line
with the step, the distance to the goal and the estimate's error; with depth on, the depth
image the student sees sits in a corner. The episode auto-resets if the object drops.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm.auto import tqdm

from dexhier.envs import ReorientConfig
from dexhier.envs.video import RolloutRecorder, VideoConfig
from dexhier.evaluation.contenders import Contender
from dexhier.evaluation.episodes import with_goal
from dexhier.stages.hierarchy import hierarchy_env


@dataclass(frozen=True)
class RolloutVideoConfig:
    """The rollout video (``rollout.mp4``; GIF without the ``video`` extra), the ``video`` section.

    Args:
        enabled: write it (needs an OpenGL backend for MuJoCo's renderer).
        contender: a hierarchical contender that estimates the pose (``hierarchy/estimate``
            or ``heuristic/estimate``).
        protocol: goal protocol (so3 | single | multi).
        steps: control steps (= frames, at the env's 20 Hz).
        width / height: pixels of a frame.
        progress: a tqdm bar over the rollout.
    """

    enabled: bool = True
    contender: str = "hierarchy/estimate"
    protocol: str = "so3"
    steps: int = 60
    width: int = 480
    height: int = 360
    progress: bool = True

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"video.steps must be >= 1, got {self.steps}")


@torch.no_grad()
def write_rollout_video(contender: Contender, env: ReorientConfig, cfg: RolloutVideoConfig, path: Path, *,
                        device, seed: int) -> Path:
    """Runs ``contender`` in one world for ``cfg.steps`` steps, renders each step and writes
    the video to ``path``; returns the path written."""
    policy = contender.module
    if contender.skill_spec is None or getattr(policy, "estimator", None) is None:
        raise ValueError(f"video.contender={contender.name!r}: the video needs a hierarchical policy with an "
                         "estimator (hierarchy/estimate or heuristic/estimate)")
    stack = hierarchy_env(with_goal(env, cfg.protocol, 1), policy=policy, skill_spec=contender.skill_spec,
                          device=device, seed=seed)  # fmt: skip
    stack.set_seed(seed)
    render = VideoConfig(width=cfg.width, height=cfg.height, depth_inset=stack.base_env.camera is not None)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with RolloutRecorder(stack, world=0, config=render) as recorder:
            td = stack.reset()
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                for _ in tqdm(range(cfg.steps), desc="video rollout", disable=not cfg.progress):
                    td = policy(td)
                    recorder.record(td)
                    _, td = stack.step_and_maybe_reset(td)
            return recorder.write(path)
    finally:
        stack.close()
