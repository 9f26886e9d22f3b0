"""dexhier.stages: the training stages, each a typed config and a builder of its parts.

:data:`STAGES` maps each stage script's name to its :class:`~dexhier.stages.runner.Stage`:
``train_skill_teacher`` (0a, :mod:`teacher`), ``distill_skill`` (0b, :mod:`distill`),
``train_planner`` (1, :mod:`planner`), ``train_baseline`` (:mod:`baseline`) and
``train_estimator`` (2, :mod:`estimator`). The scripts in ``experiments/`` are hydra entry
points over :func:`run_stage`; each stage's defaults are its config dataclass's
(:mod:`dexhier.stages.config`).

Example:
    >>> from dexhier.stages import STAGES
    >>> from dexhier.stages.config import defaults_tree
    >>> sorted(STAGES)
    ['distill_skill', 'train_baseline', 'train_estimator', 'train_planner', 'train_skill_teacher']
    >>> defaults_tree(STAGES["train_planner"].config)["ppo"]["lr"]  # PPOConfig's
    0.005
"""

from dexhier.stages.baseline import BASELINE
from dexhier.stages.distill import DISTILL
from dexhier.stages.estimator import ESTIMATOR
from dexhier.stages.planner import PLANNER
from dexhier.stages.runner import Stage, run_stage
from dexhier.stages.teacher import TEACHER

STAGES: dict[str, Stage] = {s.name: s for s in (TEACHER, DISTILL, PLANNER, BASELINE, ESTIMATOR)}

__all__ = ["STAGES", "Stage", "run_stage"]
