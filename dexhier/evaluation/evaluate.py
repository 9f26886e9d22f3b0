"""``evaluate``: the hierarchy, the heuristic planner and the from-scratch baseline, each from the
noisy state (stage 1) and the estimated state (stage 2), on the SO(3), Single and Multi
protocols, over the seeds given (a list of checkpoints per option); the robustness sweeps; a
rendered rollout video; and the paper's figures from whatever runs exist.

Writes under ``out_dir``: results.md/.csv (every row, per seed) and results_stages.md (stage 1
beside stage 2); table1.md/.csv (Table I, :mod:`~dexhier.evaluation.paper`);
sweep_<name>.csv/.md/.png (:mod:`~dexhier.evaluation.sweeps`); rollout.mp4
(:mod:`~dexhier.evaluation.video`); fig3_speedup.md/.csv and fig3_<noise>.png
(:mod:`~dexhier.evaluation.fig3`); fig6_ablation and fig6_ladder .md/.csv/.png
(:mod:`~dexhier.evaluation.fig6`); curve_<key>.png. What is missing (a checkpoint, a run, a
cell) is listed in the Markdown, never guessed. The sweeps and the video use the first seed's
checkpoints.

Config: :class:`EvaluateConfig`, registered with hydra as ``evaluate_defaults``.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm.auto import tqdm

from dexhier.envs import GOAL_PROTOCOLS, ReorientConfig
from dexhier.evaluation.contenders import (
    KNOWN,
    build_contenders,
    planner_success,
    seed_count,
    select,
)
from dexhier.evaluation.episodes import with_goal
from dexhier.evaluation.fig3 import CurvesConfig, training_curves
from dexhier.evaluation.fig6 import CollationConfig, collate_fig6, write_fig6
from dexhier.evaluation.paper import write_paper_table
from dexhier.evaluation.plots import plot_curves, pyplot
from dexhier.evaluation.sweeps import SweepsConfig, run_sweeps
from dexhier.evaluation.tables import write_stage_table, write_table
from dexhier.evaluation.video import RolloutVideoConfig, write_rollout_video
from dexhier.modules import FromScratchConfig, PlannerConfig
from dexhier.stages.config import default_of, env_section, from_hydra, register, section
from dexhier.stages.estimator import EstimatorOptions
from dexhier.stages.hierarchy import PLANNER_LATENT
from dexhier.stages.runner import check_device, quiet_warp
from dexhier.stages.skills import SkillConfig

Checkpoints = str | tuple[str, ...] | None
PLOTS = ("auto", "true", "false")


@dataclass(frozen=True, kw_only=True)
class EvaluateModels:
    """The untrained networks of smoke runs (``allow_untrained`` without checkpoints)."""

    planner: PlannerConfig = section(PlannerConfig, set_by={"latent_dim": PLANNER_LATENT})
    """The hierarchy's planner."""
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    """The estimators (the hierarchy's reads z, the baseline's does not)."""
    baseline: FromScratchConfig = field(default_factory=FromScratchConfig)
    """The from-scratch baseline."""


@dataclass(frozen=True, kw_only=True)
class EvaluateConfig:
    """``evaluate``'s keys. Each checkpoint option takes a checkpoint, a run folder, a record name
    or a list of them, one per training seed (Table I's mean ± std; an estimator list pairs with
    its policy's list by position); null leaves those rows out, listed as missing, unless
    ``allow_untrained``."""

    stage: str = "evaluate"
    """The script's name (names the default ``out_dir``)."""
    seed: int = 0
    """Seed of every contender's env (they start from the same grasps and goals)."""
    device: str = "cpu"
    """Where the envs and the networks run."""
    out_dir: str = "runs/${stage}"
    """Where the tables, figures and the video go."""
    planner_checkpoint: Checkpoints = None
    """``train_planner`` runs: the hierarchy/* and heuristic/* rows."""
    estimator_checkpoint: Checkpoints = None
    """``train_estimator`` runs on those planners: their stage-2 rows."""
    baseline_checkpoint: Checkpoints = None
    """``train_baseline`` runs: the baseline/* rows."""
    baseline_estimator_checkpoint: Checkpoints = None
    """The baselines' own estimators (``train_estimator baseline_checkpoint=…``)."""
    allow_untrained: bool = False
    """Smoke runs only: untrained networks (``model``, ``skill``) where no checkpoint is given."""
    episodes: int = 64
    """Episodes (= worlds) per row."""
    episode_length: int = default_of(ReorientConfig, "episode_length")
    """Control steps each episode runs for."""
    protocols: tuple[str, ...] = GOAL_PROTOCOLS
    """Goal protocols of the table."""
    progress: bool = True
    """tqdm bars over the table (the sweeps and the video follow it)."""
    contenders: tuple[str, ...] = KNOWN
    """Table rows, ``<policy>/<state>``: stage 1 (noisy) and stage 2 (estimate)."""
    plots: str | bool = "auto"
    """PNG figures: "auto" (if matplotlib is installed), true or false."""
    sweeps: SweepsConfig = field(default_factory=SweepsConfig)
    """The robustness sweeps."""
    video: RolloutVideoConfig = field(default_factory=RolloutVideoConfig)
    """The rollout video."""
    training_curves: CurvesConfig = field(default_factory=CurvesConfig)
    """Fig. 3, from training runs' curves."""
    fig6: CollationConfig = field(default_factory=CollationConfig)
    """Fig. 6, collated from run folders."""
    curve_runs: tuple[str, ...] = ()
    """Run folders of one stage over seeds: mean ± std curves of ``curve_keys``."""
    curve_keys: tuple[str, ...] = ("reward", "success")
    """The curve columns plotted for ``curve_runs``."""
    env: ReorientConfig = env_section(ReorientConfig, num_worlds="episodes= (one world per episode)",
                                      goal="protocols= (each protocol in turn)")  # fmt: skip
    """The reorientation env."""
    skill: SkillConfig = section(SkillConfig, set_by={
        "checkpoint": "planner_checkpoint= (a planner checkpoint holds its skill)",
        "allow_untrained": "the top-level allow_untrained=",
        "autocast": "evaluate runs every contender in full precision, so that one table compares them"})
    """The untrained skill of smoke runs."""
    model: EvaluateModels = field(default_factory=EvaluateModels)
    """The untrained networks of smoke runs."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "plots", str(self.plots).lower())
        if self.plots not in PLOTS:
            raise ValueError(f"plots={self.plots!r}; choose one of {PLOTS}")
        unknown = sorted(set(self.protocols) - set(GOAL_PROTOCOLS))
        if unknown or not self.protocols:
            raise ValueError(f"protocols={list(self.protocols)}; choose from {list(GOAL_PROTOCOLS)}")
        if self.episodes < 1 or self.episode_length < 1:
            raise ValueError(f"episodes and episode_length must be >= 1, got {self.episodes}, {self.episode_length}")


register("evaluate", EvaluateConfig)


def _table(cfg: EvaluateConfig, device, out: Path) -> tuple[dict, dict[str, str]]:
    """Every seed's table rows; returns the first seed's contenders (for the sweeps and the video)
    and the missing contenders (name → the option that would give them)."""
    names, rows, first, missing = list(cfg.contenders), [], {}, {}
    for seed in range(seed_count(cfg)):
        contenders, absent = build_contenders(cfg, device, seed=seed)
        if seed == 0:
            first, missing = contenders, {n: why for n, why in absent.items() if n in names}
            select(contenders, names, purpose="table")  # unknown names raise, missing ones warn
        chosen = [contenders[n] for n in names if n in contenders]
        for protocol in cfg.protocols:
            env = with_goal(cfg.env, protocol, cfg.episodes)
            for contender in tqdm(chosen, desc=f"table {protocol} seed {seed}", disable=not cfg.progress):
                figures = contender.evaluate(env)
                rows.append({"policy": figures.pop("policy"), "protocol": protocol, "state": figures.pop("state"),
                             "seed": seed, **figures})  # fmt: skip
    if not rows:
        warnings.warn("no checkpoint given (and allow_untrained=false): no table, sweeps or video", stacklevel=2)
        return first, missing
    _, md_path = write_table(rows, out, missing=missing)
    stages_path = write_stage_table(rows, out)
    _, table1 = write_paper_table(rows, out, missing=missing)
    for path in (md_path, stages_path, table1):
        print(path.read_text())
    return first, missing


def _video(cfg: EvaluateConfig, contenders, missing, out: Path, device) -> None:
    video = cfg.video
    if not video.enabled:
        return
    if video.contender not in contenders:
        if video.contender in missing:
            warnings.warn(f"video.contender={video.contender!r} is missing (needs {missing[video.contender]}): "
                          "no rollout video", stacklevel=2)  # fmt: skip
            return
        raise ValueError(f"video.contender={video.contender!r} is not built; built: {sorted(contenders)}")
    path = write_rollout_video(contenders[video.contender], cfg.env, video, out / "rollout.mp4", device=device,
                               seed=cfg.seed)  # fmt: skip
    print(f"[dexhier] evaluate: {path}")


def _sweeps(cfg: EvaluateConfig, contenders, out: Path, plt) -> None:
    if not any(n in contenders for n in cfg.sweeps.contenders):
        warnings.warn(f"none of sweeps.contenders {list(cfg.sweeps.contenders)} is built: no sweeps", stacklevel=2)
        return
    run_sweeps(cfg.sweeps, contenders, cfg.env, episodes=cfg.episodes, out_dir=out, plt=plt)


def _figures(cfg: EvaluateConfig, device, out: Path, plt) -> None:
    """Fig. 3 and Fig. 6 from the run folders given (each skipped when none is given)."""
    curves = cfg.training_curves
    if curves.hierarchy or curves.baseline:
        training_curves(curves, out_dir=out, plt=plt)
        print((out / "fig3_speedup.md").read_text())
    collation = cfg.fig6
    if collation.planner_runs:
        env = with_goal(cfg.env, collation.protocol, cfg.episodes)
        tables, missing = collate_fig6(collation, functools.partial(planner_success, cfg, device, env=env))
        for path in write_fig6(tables, missing, out_dir=out, plt=plt, protocol=collation.protocol):
            if path.suffix == ".md":
                print(path.read_text())


def run_evaluate(composed: Any) -> Path:
    """Run ``evaluate`` from its composed hydra config; returns the output folder."""
    quiet_warp()
    cfg = from_hydra(EvaluateConfig, composed)
    device, out = check_device(cfg.device), Path(cfg.out_dir)
    torch.manual_seed(cfg.seed)
    plt = pyplot(cfg.plots)
    contenders, missing = _table(cfg, device, out)
    if contenders:
        _sweeps(cfg, contenders, out, plt)
        _video(cfg, contenders, missing, out, device)
    _figures(cfg, device, out, plt)
    if plt is not None and cfg.curve_runs:
        for key in cfg.curve_keys:
            plot_curves(plt, list(cfg.curve_runs), key=key, out=out / f"curve_{key.replace('/', '_')}.png")
    print(f"[dexhier] evaluate: results in {out}")
    return out
