"""Plain mappings (hydra sections) into validated dataclasses: nested fields, typos, defaults."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
from omegaconf import OmegaConf

from dexhier.config import dataclass_from
from dexhier.envs.config import HORA_DEPTH_CAMERA, InHandConfig
from dexhier.envs.scene import SceneConfig
from dexhier.render import DepthNoiseConfig, DepthRendererConfig
from dexhier.training.env_factory import make_env_config


def test_nested_mappings_update_the_fields_defaults():
    options = OmegaConf.create({"num_worlds": 4, "depth_noise": {"gaussian_std": 0.005, "false_positive_depth": [0.2, 0.3]},
                                "depth_renderer": {"splat_scale": 1.2, "camera": {"height": 48, "width": 48}},
                                "scene": {"objects": ["tennis_ball"]}})  # fmt: skip
    cfg = make_env_config("reorient", options, device="cpu", seed=0)
    assert isinstance(cfg.depth_noise, DepthNoiseConfig) and cfg.depth_noise.gaussian_std == 0.005
    assert cfg.depth_noise.false_positive_depth == (0.2, 0.3)  # lists become tuples at every level
    assert isinstance(cfg.depth_renderer, DepthRendererConfig) and cfg.depth_renderer.splat_scale == 1.2
    cam = cfg.depth_renderer.camera
    assert (cam.height, cam.width) == (48, 48)
    # the rest of the env's own default camera (HORA's crop FOV), not CameraConfig's defaults
    assert cam.hfov_deg == HORA_DEPTH_CAMERA.hfov_deg and cam.lookat == HORA_DEPTH_CAMERA.lookat
    assert cfg.scene.objects == ("tennis_ball",)


@pytest.mark.parametrize(("options", "message"), [
    ({"depth_noise": {"gausian_std": 0.01}}, r"depth_noise: DepthNoiseConfig has no option\(s\) \['gausian_std'\]"),
    ({"depth_renderer": {"camera": {"heigth": 3}}}, r"CameraConfig has no option\(s\) \['heigth'\]"),
    ({"depth_noise": {"dropout_prob": 2.0}}, r"depth_noise: dropout_prob must be a probability"),
    ({"num_world": 4}, r"has no option\(s\) \['num_world'\]"),
])  # fmt: skip
def test_typos_and_bad_values_name_the_nested_field(options, message):
    with pytest.raises(ValueError, match=message):
        make_env_config("rotation", options, device="cpu", seed=0)


def test_a_dataclass_field_without_default_is_built_from_its_type():
    @dataclass(frozen=True)
    class Outer:
        noise: DepthNoiseConfig
        scale: float = 1.0

    out = dataclass_from(Outer, {"noise": {"scale_std": 0.1}})
    assert out.noise == DepthNoiseConfig(scale_std=0.1) and out.scale == 1.0


def test_stage_command_line_reaches_nested_env_options():
    from helpers.stages import typed

    cfg = typed("train_planner", "preset=smoke", "+env.depth_noise.gaussian_std=0.005",
                "+env.depth_renderer.camera.pos_std=0.0")  # as the README gives them
    assert cfg.env.depth_noise.gaussian_std == 0.005 and cfg.env.depth_renderer.camera.pos_std == 0.0
    assert cfg.env.depth_renderer.camera.hfov_deg == HORA_DEPTH_CAMERA.hfov_deg  # the rest: the env's defaults


def test_optional_sections_null_means_default_and_mappings_need_a_section():
    @dataclass(frozen=True)
    class Holder:
        noise: DepthNoiseConfig | None = None
        weights: float | dict = 0.0
        scene: SceneConfig = field(default_factory=SceneConfig)

    built = dataclass_from(Holder, {"noise": {"offset_std": 0.01}, "weights": {"a": [1, 2]}, "scene": None})
    assert built.noise == DepthNoiseConfig(offset_std=0.01)  # X | None: the mapping still builds X
    assert built.weights == {"a": (1, 2)} and built.scene == SceneConfig()  # null: the default
    assert dataclass_from(Holder, {"noise": None}).noise is None  # None is a value where it is allowed
    with pytest.raises(ValueError, match=r"Holder.noise: DepthNoiseConfig has no option\(s\) \['ofset_std'\]"):
        dataclass_from(Holder, {"noise": {"ofset_std": 0.01}})
    with pytest.raises(TypeError, match="InHandConfig.num_worlds is a <class 'int'>, not a nested section"):
        dataclass_from(InHandConfig, {"num_worlds": {"a": 1}})
