"""Run one training stage from its hydra config: seed, logger, loop, checkpoints, summary.

Every stage config has the same top-level loop keys (``seed``, ``device``, ``out_dir``,
``resume``, ``logger``, ``total_frames``, ``horizon``, ``checkpoint_every``, ``log_every``,
``max_minutes``, ``progress``, ``crash_after_iteration``; optional ``exact_resume``,
``keep_checkpoints``, ``float32_matmul_precision``, ``video_every``, ``video_steps``) plus ``env`` and its own sections.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from dexhier.training import LoopConfig, StageParts, TrainResult, make_logger, train
from dexhier.training.checkpoint import resolve_resume


def check_device(device: str) -> torch.device:
    """``torch.device(device)``; raises when CUDA is asked for and absent."""
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"device={device!r} but CUDA is not available; use device=cpu (and preset=smoke)")
    return dev


MATMUL_PRECISIONS = ("highest", "high", "medium")


def set_matmul_precision(cfg: DictConfig) -> str:
    """Apply ``cfg.float32_matmul_precision`` (default "highest") process-wide and return it.

    "high" lets float32 matmuls run on TF32 tensor cores (CUDA): ~10 bits of mantissa in the
    products, float32 accumulation. The full presets use it; the smoke presets keep "highest".
    """
    precision = str(cfg.get("float32_matmul_precision", "highest"))
    if precision not in MATMUL_PRECISIONS:
        raise ValueError(f"float32_matmul_precision={precision!r}; choose one of {MATMUL_PRECISIONS}")
    torch.set_float32_matmul_precision(precision)
    return precision


def quiet_warp() -> None:
    """Silence Warp's per-kernel load messages (they drown the progress bar)."""
    try:
        import warp as wp
    except ImportError:
        return
    wp.config.log_level = wp.LOG_WARNING  # Warp 1.19 logs by level (its old `quiet` flag no longer does)


def loop_config(cfg: DictConfig, frames_per_batch: int) -> LoopConfig:
    return LoopConfig(
        total_frames=int(cfg.total_frames), frames_per_batch=frames_per_batch,
        checkpoint_every=int(cfg.checkpoint_every), out_dir=str(cfg.out_dir), seed=int(cfg.seed),
        resume=cfg.resume, max_minutes=cfg.max_minutes, log_every=int(cfg.log_every),
        exploration=str(cfg.get("exploration", "random")), progress=bool(cfg.progress),
        crash_after_iteration=cfg.crash_after_iteration, exact_resume=bool(cfg.get("exact_resume", True)),
        keep_checkpoints=bool(cfg.get("keep_checkpoints", False)),
        video_every=int(cfg.get("video_every", 0)), video_steps=int(cfg.get("video_steps", 100)),
        config=OmegaConf.to_container(cfg, resolve=True),
    )  # fmt: skip


def video_env_options(env_options) -> dict:
    """A stage's env options for its rollout videos: one world, a full first episode."""
    return {**OmegaConf.to_container(env_options, resolve=True), "num_worlds": 1, "stagger_episodes": False}


def run_stage(cfg: DictConfig, build: Callable[[DictConfig, torch.device], StageParts]) -> TrainResult:
    """Build the stage, train it, write ``summary.json``; returns the loop's result."""
    quiet_warp()
    device = check_device(str(cfg.device))
    resolve_resume(cfg.resume, cfg.out_dir)  # a refused out_dir or a missing checkpoint fails before the build
    set_matmul_precision(cfg)
    torch.manual_seed(int(cfg.seed))
    parts = build(cfg, device)
    frames_per_batch = int(cfg.env.num_worlds) * int(cfg.horizon)
    loop = loop_config(cfg, frames_per_batch)
    out_dir = Path(loop.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    logger = make_logger(str(cfg.logger), out_dir=out_dir, exp_name=str(cfg.get("run_name") or cfg.stage),
                         project=str(cfg.get("wandb_project", "dexhier")), config=loop.config)  # fmt: skip
    try:
        result = train(parts, loop, logger=logger)
    finally:
        parts.env.close()
        if logger is not None and hasattr(logger, "experiment") and hasattr(logger.experiment, "finish"):
            logger.experiment.finish()
    last = result.curve[-1] if result.curve else {}
    summary = {"stage": cfg.stage, "iterations": result.iterations, "frames": result.frames,
               "stopped_early": result.stopped_early, "checkpoint": str(result.checkpoint), "last": last}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if not result.curve:
        warnings.warn("no iteration was logged (total_frames < one batch?)", stacklevel=2)
    print(f"[dexhier] {cfg.stage}: {result.iterations} iterations, {result.frames} frames -> {out_dir}")
    return result
