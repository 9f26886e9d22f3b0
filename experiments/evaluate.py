"""Evaluate the hierarchy, the heuristic planner and the from-scratch baseline, each from the
noisy state (stage 1) and the estimated state (stage 2), on the SO(3), Single and Multi
protocols, over the seeds given (a list of checkpoints per option); robustness sweeps
(observation noise, physics randomization, held-out objects); a rendered rollout video with the estimated
pose beside the true one; and the paper's figures from whatever runs exist.

Writes under ``out_dir``: results.md/.csv (every row, per seed) and results_stages.md (stage 1
beside stage 2); table1.md/.csv (Table I: success stage 1 → stage 2 and the smoothness figures,
ours vs the baseline, mean ± std over seeds, the paper's numbers beside); sweep_<name>.csv/.md/.png;
rollout.mp4; fig3_speedup.md/.csv and fig3_<noise>.png (Fig. 3, from the runs' training curves);
fig6_ablation and fig6_ladder .md/.csv/.png (Fig. 6, collated from run folders); curve_<key>.png.
What is missing (a checkpoint, a run, a cell) is listed in the Markdown, never guessed.

    python experiments/evaluate.py                                          # smoke (untrained)
    python experiments/evaluate.py preset=full \
        'planner_checkpoint=[runs/train_planner/seed0,runs/train_planner/seed1,runs/train_planner/seed2]' \
        'estimator_checkpoint=[runs/train_estimator/seed0,runs/train_estimator/seed1,runs/train_estimator/seed2]' \
        'baseline_checkpoint=[runs/train_baseline/seed0,runs/train_baseline/seed1]' \
        'baseline_estimator_checkpoint=[runs/train_estimator_baseline/seed0,runs/train_estimator_baseline/seed1]' \
        'training_curves.hierarchy=[runs/train_planner/*]' 'training_curves.baseline=[runs/train_baseline/*]' \
        'fig6.planner_runs=[runs/sweeps/<ablation>/*,runs/sweeps/<ladder>/*]' 'fig6.estimator_runs=[runs/fig6_estimators/*]'

The sweeps and the video use the first seed's checkpoints.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig
from stages.contenders import build_contenders, planner_success, seed_count, select
from stages.evaluation import with_goal, write_paper_table, write_stage_table, write_table
from stages.plots import CurvesConfig, plot_curves, pyplot, training_curves
from stages.runner import check_device, quiet_warp
from stages.sweeps import CollationConfig, collate_fig6, run_sweeps, sweeps_config, write_fig6
from stages.video import VideoConfig, write_rollout_video
from tqdm.auto import tqdm

from dexhier.config import dataclass_from, plain


def _table(cfg: DictConfig, device, out: Path) -> tuple[dict, dict[str, str]]:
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
            opts = with_goal(plain(cfg.env), protocol, int(cfg.episodes))
            for contender in tqdm(chosen, desc=f"table {protocol} seed {seed}", disable=not cfg.progress):
                figures = contender.evaluate(opts)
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


def _video(cfg: DictConfig, contenders, missing, out: Path, device) -> None:
    video = dataclass_from(VideoConfig, cfg.video)
    if not video.enabled:
        return
    if video.contender not in contenders:
        if video.contender in missing:
            warnings.warn(f"video.contender={video.contender!r} is missing (needs {missing[video.contender]}): "
                          "no rollout video", stacklevel=2)  # fmt: skip
            return
        raise ValueError(f"video.contender={video.contender!r} is not built; built: {sorted(contenders)}")
    path = write_rollout_video(contenders[video.contender], plain(cfg.env), video, out / "rollout.mp4",
                               device=device, seed=int(cfg.seed))  # fmt: skip
    print(f"[dexhier] evaluate: {path}")


def _sweeps(cfg: DictConfig, contenders, out: Path, plt) -> None:
    sweeps = sweeps_config(cfg.sweeps)
    if not any(n in contenders for n in sweeps.contenders):
        warnings.warn(f"none of sweeps.contenders {list(sweeps.contenders)} is built: no sweeps", stacklevel=2)
        return
    run_sweeps(sweeps, contenders, plain(cfg.env), episodes=int(cfg.episodes), out_dir=out, plt=plt)


def _figures(cfg: DictConfig, device, out: Path, plt) -> None:
    """Fig. 3 and Fig. 6 from the run folders given (each skipped when none is given)."""
    curves = dataclass_from(CurvesConfig, cfg.training_curves)
    if curves.hierarchy or curves.baseline:
        training_curves(curves, out_dir=out, plt=plt)
        print((out / "fig3_speedup.md").read_text())
    collation = dataclass_from(CollationConfig, cfg.fig6)
    if collation.planner_runs:
        opts = with_goal(plain(cfg.env), collation.protocol, int(cfg.episodes))
        tables, missing = collate_fig6(collation, functools.partial(planner_success, cfg, device, env_options=opts))
        for path in write_fig6(tables, missing, out_dir=out, plt=plt, protocol=collation.protocol):
            if path.suffix == ".md":
                print(path.read_text())


@hydra.main(config_path="configs/evaluate", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    quiet_warp()
    device, out = check_device(str(cfg.device)), Path(cfg.out_dir)
    torch.manual_seed(int(cfg.seed))
    plt = pyplot(str(cfg.plots).lower())
    contenders, missing = _table(cfg, device, out)
    if contenders:
        _sweeps(cfg, contenders, out, plt)
        _video(cfg, contenders, missing, out, device)
    _figures(cfg, device, out, plt)
    if plt is not None and cfg.curve_runs:
        for key in cfg.curve_keys:
            plot_curves(plt, list(cfg.curve_runs), key=key, out=out / f"curve_{key.replace('/', '_')}.png")
    print(f"[dexhier] evaluate: results in {out}")


if __name__ == "__main__":
    main()
