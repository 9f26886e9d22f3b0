"""dexhier.objectives: what each stage optimises, and the learners that do it.

:class:`PPOConfig`/:class:`PPOLearner` (GAE, clipped PPO loss, adaptive-KL learning rate,
value normalisation), skill distillation (:mod:`distill`) and the estimator's pose loss
(:mod:`estimator_loss`). Each learner has ``update(batch)``, ``state_dict()`` and
``load_state_dict()``, what ``dexhier.training.train`` drives.
"""

from dexhier.objectives.adaptive_lr import AdaptiveKLLearningRate
from dexhier.objectives.ppo import PPOLearner
from dexhier.objectives.ppo_config import PPOConfig

__all__ = ["AdaptiveKLLearningRate", "PPOConfig", "PPOLearner"]
