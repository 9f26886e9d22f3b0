"""The W&B sweep files name real options of the scripts they run (hydra refuses unknown keys)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = sorted((ROOT / "experiments" / "sweeps").glob("*.yaml"))


def _first_value(spec: dict):
    return spec["values"][0] if "values" in spec else spec.get("value", spec.get("min"))


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.name)
def test_sweep_parameters_override_the_programs_config(path):
    sweep = OmegaConf.to_container(OmegaConf.load(path), resolve=False)  # W&B's ${...} stay as text
    program = ROOT / sweep["program"]
    assert program.exists(), sweep["program"]
    assert sweep["metric"]["name"] in ("success", "reward"), "a figure the training loop logs"
    overrides = [f"{k}={_first_value(v)}" for k, v in sweep["parameters"].items()]
    # the command's own overrides, as the agent passes them (its ${...} macros are W&B's)
    fixed = [c for c in sweep["command"][1:] if not (c.startswith("${") and c.endswith("}"))]
    assert any(c.startswith("skill.checkpoint=") for c in fixed), "a full planner run needs its skill"
    with pytest.MonkeyPatch.context() as env:
        env.setenv("WANDB_SWEEP_ID", "sweep1")
        env.setenv("WANDB_RUN_ID", "run7")
        with initialize_config_dir(config_dir=str(ROOT / "experiments" / "configs" / program.stem),
                                   version_base="1.3"):  # fmt: skip
            cfg = compose("config", overrides=[*fixed, *overrides])
        assert cfg.out_dir == "runs/sweeps/sweep1/run7"  # one folder per run: a fresh run refuses a used one
    for key, spec in sweep["parameters"].items():
        node = cfg
        for part in key.split("."):
            node = node[part]
        assert node == _first_value(spec), key
