"""The module configs refuse sizes and weights that cannot work, in a message naming the field."""

from __future__ import annotations

import pytest

from dexhier.modules.depth_encoder import DepthEncoderConfig
from dexhier.modules.estimator import EstimatorConfig
from dexhier.modules.planner_inputs import PlannerConfig
from dexhier.modules.skill_student import StudentConfig


@pytest.mark.parametrize(("make", "field"), [
    (lambda: StudentConfig(num_heads=0), "num_heads"),
    (lambda: EstimatorConfig(num_heads=0), "num_heads"),
    (lambda: EstimatorConfig(d_model=0), "d_model"),
    (lambda: DepthEncoderConfig(strides=(2, 0, 2, 2)), "strides"),
    (lambda: PlannerConfig(axis_entropy_coeff=-1.0), "axis_entropy_coeff"),
], ids=["student_heads", "estimator_heads", "estimator_width", "depth_stride", "planner_entropy"])
def test_module_configs_refuse_empty_sizes_and_negative_weights(make, field):
    with pytest.raises(ValueError, match=field):
        make()
