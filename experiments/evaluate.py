"""Evaluate the hierarchy, the heuristic planner and the from-scratch baseline, each from the
noisy state (stage 1) and the estimated state (stage 2), on the SO(3), Single and Multi
protocols; robustness sweeps (observation noise, physics randomization, held-out objects); a
rollout GIF with the estimated pose beside the true one; training curves over seeds.

Writes results.md/.csv (+ results_stages.md: stage 1 beside stage 2), sweep_<name>.csv/.md/.png,
rollout.gif and curve_<key>.png under ``out_dir``.

    python experiments/evaluate.py                                          # smoke (untrained)
    python experiments/evaluate.py preset=full planner_checkpoint=runs/train_planner/seed0/latest.pt \
        estimator_checkpoint=runs/train_estimator/seed0/latest.pt baseline_checkpoint=runs/train_baseline/seed0/latest.pt \
        baseline_estimator_checkpoint=runs/train_estimator_baseline/seed0/latest.pt

A contender whose checkpoint is not given is left out and listed as missing under the table.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig
from stages.contenders import build_contenders, select
from stages.evaluation import with_goal, write_stage_table, write_table
from stages.plots import plot_curves, pyplot
from stages.runner import check_device, quiet_warp
from stages.sweeps import run_sweeps, sweeps_config
from stages.video import VideoConfig, record_rollout, write_gif
from tqdm.auto import tqdm

from dexhier.objectives.config_utils import dataclass_from, plain


def _table(cfg: DictConfig, contenders, missing: dict[str, str], out: Path) -> None:
    chosen = select(contenders, list(cfg.contenders), purpose="table")
    rows = []
    for protocol in cfg.protocols:
        opts = with_goal(plain(cfg.env), protocol, int(cfg.episodes))
        for contender in tqdm(chosen, desc=f"table {protocol}", disable=not cfg.progress):
            figures = contender.evaluate(opts)
            rows.append({"policy": figures.pop("policy"), "protocol": protocol, "state": figures.pop("state"), **figures})
    absent = {name: why for name, why in missing.items() if name in cfg.contenders}
    csv_path, md_path = write_table(rows, out, missing=absent)
    stages_path = write_stage_table(rows, out)
    print(md_path.read_text())
    print(stages_path.read_text())


def _video(cfg: DictConfig, contenders, out: Path, plt, device) -> None:
    video = dataclass_from(VideoConfig, cfg.video)
    if not video.enabled:
        return
    if plt is None:
        warnings.warn("plots are off (or matplotlib is missing): no rollout.gif", stacklevel=2)
        return
    if video.contender not in contenders:
        raise ValueError(f"video.contender={video.contender!r} is not built; built: {sorted(contenders)}")
    frames = record_rollout(contenders[video.contender], plain(cfg.env), video, device=device, seed=int(cfg.seed))
    print(f"[dexhier] evaluate: {write_gif(plt, frames, out / 'rollout.gif', video)}")


@hydra.main(config_path="configs/evaluate", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    quiet_warp()
    device, out = check_device(str(cfg.device)), Path(cfg.out_dir)
    torch.manual_seed(int(cfg.seed))
    contenders, missing = build_contenders(cfg, device)
    _table(cfg, contenders, missing, out)
    plt = pyplot(str(cfg.plots).lower())
    run_sweeps(sweeps_config(cfg.sweeps), contenders, plain(cfg.env), episodes=int(cfg.episodes), out_dir=out, plt=plt)
    _video(cfg, contenders, out, plt, device)
    if plt is not None and cfg.curve_runs:
        for key in cfg.curve_keys:
            plot_curves(plt, list(cfg.curve_runs), key=key, out=out / f"curve_{key.replace('/', '_')}.png")
    print(f"[dexhier] evaluate: results in {out}")


if __name__ == "__main__":
    main()
