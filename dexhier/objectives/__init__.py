"""dexhier.objectives: PPO, skill distillation, estimator loss, env stacks and the training loop.

Public pieces: :class:`PPOConfig`/:class:`PPOLearner` (GAE + ClipPPOLoss + adaptive KL),
:class:`LoopConfig`/:class:`StageParts`/:func:`train` (the resumable collect-learn-log loop),
checkpoints (:mod:`checkpoint`) and loggers (:mod:`run_logging`).
"""

from dexhier.objectives.adaptive_lr import AdaptiveKLLearningRate
from dexhier.objectives.checkpoint import load_checkpoint, save_atomic, save_checkpoint
from dexhier.objectives.episode_metrics import batch_metrics
from dexhier.objectives.ppo import PPOLearner
from dexhier.objectives.ppo_config import PPOConfig
from dexhier.objectives.run_logging import make_logger
from dexhier.objectives.trainer import LoopConfig, StageParts, TrainResult, stage_collector, train

__all__ = [
    "AdaptiveKLLearningRate", "LoopConfig", "PPOConfig", "PPOLearner", "StageParts", "TrainResult",
    "batch_metrics", "load_checkpoint", "make_logger", "save_atomic", "save_checkpoint", "stage_collector",
    "train",
]  # fmt: skip
