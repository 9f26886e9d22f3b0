"""dexhier.modules: TensorDictModules of the hierarchy (skill, planner, estimator, baselines).

Key names and shapes are those of ``dexhier.keys``; every public class documents its
``in_keys``/``out_keys``. Composite planner actors need
``tensordict.nn.set_composite_lp_aggregate(False).set()``; ``make_planner_actor`` calls it.
"""

from dexhier.modules.baselines import (
    BaselineCritic,
    FromScratchConfig,
    FromScratchNet,
    HeuristicPlanner,
    PlannerStateHeuristic,
    make_from_scratch_actor,
)
from dexhier.modules.categorical import SyncFreeCategorical
from dexhier.modules.deploy import DeployablePolicy, export_policy
from dexhier.modules.depth_encoder import (
    DepthEncoder,
    DepthEncoderConfig,
    make_depth_embedding_module,
)
from dexhier.modules.estimator import EstimateFedActor, EstimatorConfig, StateEstimator
from dexhier.modules.gaussian import IndependentNormal, LearnedScale
from dexhier.modules.hierarchical import HierarchicalPolicy, combine_actions
from dexhier.modules.networks import build_mlp
from dexhier.modules.planner import (
    PlannerNet,
    PlannerStateSource,
    make_planner_actor,
    make_planner_critic,
)
from dexhier.modules.planner_inputs import PLANNER_INPUT_SETS, PlannerConfig, PlannerFeatures
from dexhier.modules.skill_policy import HoldSkill, SkillAsPolicy, make_skill_ppo_actor
from dexhier.modules.skill_student import StudentConfig, StudentSkill, history_bytes
from dexhier.modules.skill_teacher import (
    TeacherConfig,
    TeacherSkill,
    TeacherSkillNet,
    make_teacher_critic,
    make_teacher_skill,
)
from dexhier.modules.transformer import SequenceEncoder

__all__ = [
    "PLANNER_INPUT_SETS", "BaselineCritic", "DeployablePolicy",
    "DepthEncoder", "DepthEncoderConfig", "EstimateFedActor", "EstimatorConfig", "FromScratchConfig", "FromScratchNet",
    "HeuristicPlanner", "HierarchicalPolicy", "HoldSkill", "IndependentNormal", "LearnedScale", "PlannerConfig",
    "PlannerFeatures", "PlannerNet", "PlannerStateHeuristic", "PlannerStateSource", "SequenceEncoder", "SkillAsPolicy", "StateEstimator",
    "StudentConfig", "StudentSkill", "SyncFreeCategorical", "TeacherConfig", "TeacherSkill", "TeacherSkillNet",
    "build_mlp", "combine_actions", "export_policy", "history_bytes",
    "make_depth_embedding_module", "make_from_scratch_actor", "make_planner_actor",
    "make_planner_critic", "make_skill_ppo_actor", "make_teacher_critic", "make_teacher_skill",
]  # fmt: skip
