"""Hand and object models, randomization, grasp cache, batched sim and the TorchRL envs."""

from dexhier.envs.config import CANONICAL_POSE, InHandConfig
from dexhier.envs.objects import ObjectSpec
from dexhier.envs.randomization import RandomizationConfig
from dexhier.envs.reorient import GOAL_PROTOCOLS, ReorientConfig, ReorientEnv
from dexhier.envs.rotation import RotationConfig, RotationEnv
from dexhier.envs.scene import SceneConfig, build_scene

ENV_REGISTRY = {"rotation": (RotationEnv, RotationConfig), "reorient": (ReorientEnv, ReorientConfig)}

__all__ = [
    "CANONICAL_POSE", "ENV_REGISTRY", "GOAL_PROTOCOLS", "InHandConfig", "ObjectSpec", "RandomizationConfig",
    "ReorientConfig", "ReorientEnv", "RotationConfig", "RotationEnv", "SceneConfig", "build_scene",
]
