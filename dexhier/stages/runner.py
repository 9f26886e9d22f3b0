"""Run one training stage from its hydra config: typed config, seed, logger, loop, summary.

A :class:`Stage` pairs a stage's config dataclass (a :class:`~dexhier.stages.config.TrainStageConfig`)
with its builder, and registers the config's defaults with hydra (``<name>_defaults``, see
:mod:`dexhier.stages.config`). :func:`run_stage` builds the typed config from the composed one,
builds the stage and trains it.

Under torchrun (``python -m torch.distributed.run --nproc-per-node R experiments/<script>.py …``)
:func:`run_stage` joins the process group first (``dexhier.distributed.init``: gloo on the CPU,
NCCL with one GPU per rank), gives each rank its share of the worlds and of the minibatches
(:func:`rank_config`, ``rank_worlds``), and leaves the logger, the summary and every file of
the run folder to rank 0. Without torchrun it is the single-process run.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from dexhier import distributed
from dexhier.envs import InHandConfig
from dexhier.stages.config import TrainStageConfig, from_hydra, register
from dexhier.training import StageParts, TrainResult, make_logger, train
from dexhier.training.checkpoint import resolve_resume


@dataclass(frozen=True)
class Stage:
    """A training stage: its name, its config dataclass and the builder of its parts.

    Making one registers the config's defaults with hydra as ``<name>_defaults``.
    """

    name: str
    config: type[TrainStageConfig]
    build: Callable[[Any, torch.device], StageParts]

    def __post_init__(self) -> None:
        register(self.name, self.config)

    def config_from(self, cfg: Any) -> Any:
        """The stage's typed config from a composed hydra config (see ``from_hydra``)."""
        return from_hydra(self.config, cfg)


def check_device(device: str) -> torch.device:
    """``torch.device(device)``; raises when CUDA is asked for and absent."""
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"device={device!r} but CUDA is not available; use device=cpu (and preset=smoke)")
    return dev


def quiet_warp() -> None:
    """Silence Warp's per-kernel load messages (they drown the progress bar)."""
    try:
        import warp as wp
    except ImportError:
        return
    wp.config.log_level = wp.LOG_WARNING


def video_env_config(env: InHandConfig) -> InHandConfig:
    """A stage's env config for its rollout videos: one world, a full first episode."""
    return dataclasses.replace(env, num_worlds=1, stagger_episodes=False)


def recorded_config(cfg: Any) -> dict:
    """The run's config as a checkpoint records it: the composed tree, resolved, without hydra's own."""
    from omegaconf import DictConfig, OmegaConf

    tree = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    tree.pop("hydra", None)
    return tree


def rank_config(config: TrainStageConfig, ranks: int, rank: int = 0) -> TrainStageConfig:
    """The config rank ``rank`` of ``ranks`` trains with: with ``rank_worlds="split"`` its share of
    ``env.num_worlds`` (the worlds from ``rank × share`` on, with their object variants) and of
    every section's ``minibatch_size``; otherwise ``config`` itself."""
    if ranks == 1 or config.rank_worlds == "each":
        return config
    shares = {"env.num_worlds": config.env.num_worlds}
    sections = [f.name for f in dataclasses.fields(config)
                if dataclasses.is_dataclass(getattr(config, f.name)) and hasattr(getattr(config, f.name), "minibatch_size")]  # fmt: skip
    shares.update({f"{name}.minibatch_size": getattr(config, name).minibatch_size for name in sections})
    uneven = [f"{key}={value}" for key, value in shares.items() if value % ranks]
    if uneven:
        raise ValueError(f"rank_worlds=split shares {', '.join(shares)} among the {ranks} ranks, so each must be a "
                         f"multiple of {ranks}; not so: {', '.join(uneven)}. Give multiples of {ranks}, or "
                         "rank_worlds=each (every rank runs them all)")
    changes = {name: dataclasses.replace(getattr(config, name), minibatch_size=getattr(config, name).minibatch_size // ranks)
               for name in sections}  # fmt: skip
    share = config.env.num_worlds // ranks
    changes["env"] = dataclasses.replace(config.env, num_worlds=share, first_world=config.env.first_world + rank * share)
    return dataclasses.replace(config, **changes)


def run_stage(cfg: Mapping | Any, stage: Stage) -> TrainResult:
    """Build the stage from the composed config ``cfg``, train it, write ``summary.json``;
    returns the loop's result. Under torchrun every rank runs this (see the module docstring)."""
    quiet_warp()
    config = stage.config_from(cfg)
    device = distributed.init(str(check_device(config.device)), timeout_minutes=config.dist_timeout_minutes)
    result = _train_stage(cfg, stage, rank_config(config, distributed.world_size(), distributed.rank()), device)
    distributed.teardown()  # not after an error: the process ends, and torchrun stops the other ranks
    return result


def _train_stage(cfg: Mapping | Any, stage: Stage, config: TrainStageConfig, device: torch.device) -> TrainResult:
    main = distributed.is_main()
    resolve_resume(config.resume, config.out_dir)  # a refused out_dir or a missing checkpoint fails before the build
    torch.set_float32_matmul_precision(config.float32_matmul_precision)
    torch.manual_seed(config.seed)
    with distributed.rank0_first():  # rank 0 writes any object caches the others then read
        parts = stage.build(config, device)
    record = recorded_config(cfg)
    out_dir = Path(config.out_dir)
    logger = None
    if main:
        out_dir.mkdir(parents=True, exist_ok=True)
        logger = make_logger(config.logger, out_dir=out_dir, exp_name=config.run_name or config.stage,
                             project=config.wandb_project, config=record)  # fmt: skip
    try:
        result = train(parts, config, config=record, logger=logger)
    finally:
        parts.env.close()
        if logger is not None and hasattr(logger, "experiment") and hasattr(logger.experiment, "finish"):
            logger.experiment.finish()
    if not main:
        return result
    last = result.curve[-1] if result.curve else {}
    summary = {"stage": config.stage, "iterations": result.iterations, "frames": result.frames,
               "stopped_early": result.stopped_early, "checkpoint": str(result.checkpoint), "last": last,
               "ranks": distributed.world_size()}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if not result.curve:
        warnings.warn("no iteration was logged (total_frames < one batch?)", stacklevel=2)
    print(f"[dexhier] {config.stage}: {result.iterations} iterations, {result.frames} frames -> {out_dir}")
    return result
