"""dexhier.training: the resumable collect-learn-log loop and what it runs on.

:class:`LoopConfig`/:class:`StageParts`/:func:`train` (the loop, :mod:`trainer`), the env
factory and the TorchRL transform stack every stage puts on the env (:mod:`env_factory`,
:mod:`env_stack`), atomic checkpoints and the checkpoints of record (:mod:`checkpoint`),
loggers (:mod:`run_logging`), batch statistics (:mod:`episode_metrics`) and training in legs
(:mod:`legs`).
"""

from dexhier.training.checkpoint import load_checkpoint, save_atomic, save_checkpoint
from dexhier.training.episode_metrics import batch_metrics
from dexhier.training.run_logging import make_logger
from dexhier.training.trainer import LoopConfig, StageParts, TrainResult, stage_collector, train

__all__ = [
    "LoopConfig", "StageParts", "TrainResult", "batch_metrics", "load_checkpoint", "make_logger", "save_atomic",
    "save_checkpoint", "stage_collector", "train",
]  # fmt: skip
