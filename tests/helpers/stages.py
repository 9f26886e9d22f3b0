"""The stages' configs as the scripts compose them, and one minibatch of each PPO stage."""

from __future__ import annotations

import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from dexhier.evaluation.evaluate import EvaluateConfig
from dexhier.evaluation.evaluate_skill import EvaluateSkillConfig
from dexhier.stages import STAGES
from dexhier.stages.config import from_hydra
from dexhier.training import stage_collector
from helpers import EXPERIMENTS

CONFIGS = EXPERIMENTS / "configs"
SCRIPTS = (*STAGES, "evaluate", "evaluate_skill")
CONFIG_CLASSES = {**{name: stage.config for name, stage in STAGES.items()}, "evaluate": EvaluateConfig,
                  "evaluate_skill": EvaluateSkillConfig}  # fmt: skip
PPO_STAGES = {"teacher": "train_skill_teacher", "planner": "train_planner", "baseline": "train_baseline"}


def composed(script: str, *overrides: str, hydra: bool = False) -> DictConfig:
    """The config ``script`` composes from its YAML files with ``overrides`` (as on its command line)."""
    with initialize_config_dir(config_dir=str(CONFIGS / script), version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=hydra)


def typed(script: str, *overrides: str):
    """The typed config of ``script`` (its config dataclass) with ``overrides``."""
    return from_hydra(CONFIG_CLASSES[script], composed(script, *overrides))


def stage_learner_and_minibatch(stage: str, device: str = "cpu", worlds: int = 4, *overrides: str):
    """``(parts, minibatch)``: the smoke preset of a PPO stage and one minibatch of its own batch."""
    name = PPO_STAGES[stage]
    cfg = typed(name, "preset=smoke", f"env.num_worlds={worlds}", "logger=none", *overrides)
    torch.manual_seed(0)
    parts = STAGES[name].build(cfg, torch.device(device))
    frames = worlds * cfg.horizon
    collector = stage_collector(parts, frames_per_batch=frames, total_frames=frames)
    batch = next(iter(collector))
    collector.shutdown(close_env=False)
    parts.learner.compute_advantage(batch)
    parts.learner.buffer.extend(batch.select(*parts.learner.buffer_keys).reshape(-1))
    return parts, parts.learner.buffer.sample()
