"""One source of defaults: the stage YAML files and their presets hold only what differs from the
stage's config dataclass, name only keys it has, and the documented command lines reach it."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers.stages import CONFIG_CLASSES, CONFIGS, SCRIPTS, typed
from omegaconf import OmegaConf

from dexhier.stages.config import MISSING, defaults_tree
from dexhier.stages.skills import SKILL_CONFIGS, SkillConfig

PACKAGES = {"_global_": (), "env": ("env",)}  # the ``# @package`` lines of the group files


def _files(script: str) -> list[Path]:
    folder = CONFIGS / script
    return [folder / "config.yaml", *sorted(folder.glob("*/*.yaml"))]


def _package(path: Path) -> tuple[str, ...]:
    first = path.read_text().splitlines()[0]
    if first.startswith("# @package "):
        return PACKAGES[first.removeprefix("# @package ").strip()]
    return ()


def _leaves(node, prefix: tuple[str, ...] = ()):
    if isinstance(node, dict) and node:
        for key, value in node.items():
            yield from _leaves(value, (*prefix, str(key)))
    else:
        yield prefix, node


def _yaml(path: Path) -> dict:
    tree = OmegaConf.to_container(OmegaConf.load(path), resolve=False) or {}
    tree.pop("defaults", None)
    for part in reversed(_package(path)):
        tree = {part: tree}
    return tree


def _lookup(tree, path: tuple[str, ...]):
    """(found, value, free): ``free`` when the path runs into a mapping whose keys are free
    (an empty mapping by default, such as ``skill.options``)."""
    node = tree
    for part in path:
        if isinstance(node, dict) and not node:
            return False, None, True
        if not isinstance(node, dict) or part not in node:
            return False, None, False
        node = node[part]
    return True, node, False


FILES = [(script, path) for script in SCRIPTS for path in _files(script)]


@pytest.mark.parametrize(("script", "path"), FILES, ids=[f"{s}/{p.relative_to(CONFIGS / s)}" for s, p in FILES])
def test_a_config_file_restates_no_default_and_names_only_known_keys(script, path):
    defaults = defaults_tree(CONFIG_CLASSES[script])
    base = _yaml(CONFIGS / script / "config.yaml")
    for key, value in _leaves(_yaml(path)):
        name = ".".join(key)
        found, default, free = _lookup(defaults, key)
        assert found or free, f"{path.name}: {name} is no key of {CONFIG_CLASSES[script].__name__}"
        if isinstance(value, str) and "${" in value:
            continue  # an interpolation ties two keys; it restates nothing
        if found and default != MISSING:
            assert value != default, f"{path.name}: {name}: {value!r} is {CONFIG_CLASSES[script].__name__}'s default"
        if path.name != "config.yaml":
            in_base, base_value, _ = _lookup(base, key)
            assert not (in_base and base_value == value), f"{path.name}: {name}: {value!r} is config.yaml's already"


@pytest.mark.parametrize("script", SCRIPTS)
@pytest.mark.parametrize("preset", ["smoke", "full"])
def test_every_preset_builds_the_typed_config_and_its_skill_options_are_known(script, preset):
    cfg = typed(script, f"preset={preset}")
    assert isinstance(cfg, CONFIG_CLASSES[script])
    skill = getattr(cfg, "skill", None)
    if isinstance(skill, SkillConfig) and skill.options:  # a free mapping: check it against its network's config
        net = SKILL_CONFIGS[skill.kind]
        net(**skill.options)  # unknown names raise
        restated = {k: v for k, v in skill.options.items() if getattr(net(), k) == v}
        assert not restated, f"{script} preset={preset}: skill.options restates {net.__name__}'s defaults {restated}"


def test_the_documented_keys_reach_their_dataclasses():
    cfg = typed("train_skill_teacher", "env.num_worlds=8", "ppo.lr=1e-3", "model.teacher.actor_hidden=[32,32]",
                "video_every=2", "max_minutes=3", "resume=auto", "+env.depth_noise.gaussian_std=0.005")  # fmt: skip
    assert (cfg.env.num_worlds, cfg.ppo.lr, cfg.model.teacher.actor_hidden) == (8, 1e-3, (32, 32))
    assert (cfg.video_every, cfg.max_minutes, cfg.resume, cfg.env.depth_noise.gaussian_std) == (2, 3, "auto", 0.005)
    full = typed("train_skill_teacher", "preset=full")
    assert (full.out_dir, full.device, full.env.num_worlds) == ("runs/train_skill_teacher/seed0", "cuda", 16384)
    planner = typed("train_planner", "skill.checkpoint=runs/distill_skill/seed0/latest.pt", "noise=high")
    assert planner.skill.checkpoint == "runs/distill_skill/seed0/latest.pt" and planner.env.object_rot_noise == 0.15
    assert typed("train_planner").ppo.lr == 5e-3  # PPOConfig's default, written nowhere else


def test_keys_a_stage_sets_itself_are_refused_with_their_source():
    with pytest.raises(ValueError, match=r"env\.seed is set by the stage \(the top-level seed=\)"):
        typed("train_skill_teacher", "+env.seed=3")
    with pytest.raises(ValueError, match=r"env\.num_worlds is set by the stage \(episodes="):
        typed("evaluate", "+env.num_worlds=8")
    with pytest.raises(ValueError, match="full precision"):
        typed("evaluate", "+skill.autocast=bf16")
    with pytest.raises(ValueError, match=r"the baseline \(baseline_checkpoint=\) has none: drop it"):
        typed("train_estimator", "baseline_checkpoint=b.pt", "skill.autocast=bf16")
    with pytest.raises(ValueError, match=r"PPOConfig has no option\(s\) \['lrr'\]"):
        typed("train_skill_teacher", "+ppo.lrr=1e-3")
