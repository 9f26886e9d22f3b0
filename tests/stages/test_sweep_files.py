"""The W&B sweep files name real options of the scripts they run (hydra refuses unknown keys and
config-group choices, the stage's dataclass wrong values)."""

from __future__ import annotations

import pytest
from helpers import EXPERIMENTS, ROOT
from helpers.stages import CONFIGS, composed, typed
from omegaconf import OmegaConf

SWEEPS = sorted((EXPERIMENTS / "sweeps").glob("*.yaml"))


def _first_value(spec: dict):
    return spec["values"][0] if "values" in spec else spec.get("value", spec.get("min"))


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.name)
def test_sweep_parameters_override_the_programs_config(path):
    sweep = OmegaConf.to_container(OmegaConf.load(path), resolve=False)  # W&B's ${...} stay as text
    program = ROOT / sweep["program"]
    assert program.exists(), sweep["program"]
    assert sweep["metric"]["name"] in ("episode_success", "success", "reward"), "a figure batch_metrics logs"
    overrides = [f"{k}={_first_value(v)}" for k, v in sweep["parameters"].items()]
    # the command's own overrides, as the agent passes them (its ${...} macros are W&B's)
    fixed = [c for c in sweep["command"][1:] if not (c.startswith("${") and c.endswith("}"))]
    assert any(c.startswith("skill.checkpoint=") for c in fixed), "a full planner run needs its skill"
    config_dir = CONFIGS / program.stem
    with pytest.MonkeyPatch.context() as env:
        env.setenv("WANDB_SWEEP_ID", "sweep1")
        env.setenv("WANDB_RUN_ID", "run7")
        cfg = composed(program.stem, *fixed, *overrides, hydra=True)
        assert cfg.out_dir == "runs/sweeps/sweep1/run7"  # one folder per run: a fresh run refuses a used one
        typed(program.stem, *fixed, *overrides)  # and the stage's dataclass takes every value
    for key, spec in sweep["parameters"].items():
        if (config_dir / key).is_dir():  # a config group: every level must be one of its files
            assert cfg.hydra.runtime.choices[key] == _first_value(spec), key
            assert all((config_dir / key / f"{v}.yaml").exists() for v in spec["values"]), key
            continue
        node = cfg
        for part in key.split("."):
            node = node[part]
        assert node == _first_value(spec), key


def test_noise_levels_pair_the_papers_rotation_and_position_noise():
    # the paper's levels: sigma_p (m) is a tenth of sigma_r (rad); stage 1 is the default
    levels = {name: typed("train_planner", f"noise={name}").env for name in ("none", "stage1", "mid", "high")}
    default = typed("train_planner").env
    direct = typed("train_planner", "noise=high", "env.object_rot_noise=0.2").env
    assert {k: (v.object_rot_noise, v.object_pos_noise) for k, v in levels.items()} == {
        "none": (0.0, 0.0), "stage1": (0.05, 0.005), "mid": (0.1, 0.01), "high": (0.15, 0.015)}
    assert (default.object_rot_noise, default.object_pos_noise) == (0.05, 0.005)
    assert direct.object_rot_noise == 0.2  # a direct override still wins over the group


def test_every_stage_builds_the_default_planner_input_and_the_ladder_sweep_covers_every_rung():
    from dexhier.modules import PLANNER_INPUT_SETS, PlannerConfig

    for stage in ("train_planner", "train_estimator", "evaluate"):
        for preset in ("smoke", "full"):
            assert typed(stage, f"preset={preset}").model.planner.inputs == PlannerConfig().inputs, (stage, preset)
    ladder = OmegaConf.load(EXPERIMENTS / "sweeps" / "ladder.yaml")
    assert list(ladder.parameters["model.planner.inputs"]["values"]) == list(PLANNER_INPUT_SETS)


def test_the_reorientation_stages_end_episodes_at_success():
    from dexhier.envs import ReorientConfig

    assert ReorientConfig().terminate_on_success
    for stage in ("train_planner", "train_baseline", "train_estimator", "evaluate"):
        assert typed(stage).env.terminate_on_success is True, stage


def test_the_baseline_trains_with_horas_penalties_and_the_planner_without():
    from dexhier.envs.metrics import PENALTY_WEIGHTS
    from dexhier.envs.rotation import RotationConfig

    def weights(stage: str) -> dict:
        env = typed(stage, "preset=full").env
        return {w: getattr(env, w) for w in PENALTY_WEIGHTS}

    assert weights("train_baseline") == {w: getattr(RotationConfig(), w) for w in PENALTY_WEIGHTS}
    assert weights("train_baseline") == {"w_linvel": 0.3, "w_pose": 0.3, "w_torque": 0.1, "w_work": 2.0}
    assert set(weights("train_planner").values()) == {0.0}
