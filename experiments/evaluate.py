"""Evaluate the hierarchy (stage 1 noisy state, stage 2 estimated state), the from-scratch
baseline and the heuristic planner on the SO(3), Single and Multi protocols; noise sweep;
training curves over seeds. Writes results.md/.csv, sweep_noise.csv and PNG plots.

    python experiments/evaluate.py                                          # smoke (untrained)
    python experiments/evaluate.py preset=full planner_checkpoint=runs/train_planner/latest.pt \
        estimator_checkpoint=runs/train_estimator/latest.pt baseline_checkpoint=runs/train_baseline/latest.pt
"""

from __future__ import annotations

import warnings
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig
from stages.baseline import baseline_config
from stages.estimator import load_hierarchy
from stages.evaluation import (
    estimator_from,
    evaluate_flat,
    evaluate_hierarchy,
    heuristic_policy,
    with_goal,
    write_table,
)
from stages.plots import plot_curves, plot_sweep, pyplot
from stages.runner import check_device, quiet_warp

from dexhier.modules import StateEstimator, make_from_scratch_actor
from dexhier.modules.estimator import EstimatorConfig
from dexhier.objectives.checkpoint import load_checkpoint
from dexhier.objectives.config_utils import dataclass_from


def _baseline(cfg: DictConfig, device):
    if cfg.baseline_checkpoint is None:
        if not cfg.allow_untrained:
            return None
        warnings.warn("baseline_checkpoint=null: evaluating an UNTRAINED baseline (smoke)", stacklevel=2)
        net_cfg = baseline_config(cfg.model.baseline)
        return make_from_scratch_actor(net_cfg).to(device), net_cfg
    state = load_checkpoint(cfg.baseline_checkpoint, map_location=device)
    net_cfg = baseline_config(state["extra"]["baseline_spec"])
    actor = make_from_scratch_actor(net_cfg).to(device)
    actor.load_state_dict(state["modules"]["actor"])
    return actor, net_cfg


@hydra.main(config_path="configs/evaluate", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    quiet_warp()
    device, out, seed, steps = check_device(str(cfg.device)), Path(cfg.out_dir), int(cfg.seed), int(cfg.episode_length)
    torch.manual_seed(seed)
    if cfg.estimator_checkpoint is not None:
        estimator = estimator_from(cfg.estimator_checkpoint, device)
    else:
        if not cfg.allow_untrained:
            raise ValueError("estimator_checkpoint is required (or allow_untrained=true for a smoke run)")
        estimator = StateEstimator(dataclass_from(EstimatorConfig, cfg.model.estimator)).to(device)
    noisy, spec, planner_spec = load_hierarchy(cfg.planner_checkpoint, cfg, device, estimator=None)
    estimated, _, _ = load_hierarchy(cfg.planner_checkpoint, cfg, device, estimator=estimator)
    estimated.skill.load_state_dict(noisy.skill.state_dict())
    estimated.planner.load_state_dict(noisy.planner.state_dict())
    heuristic = heuristic_policy(noisy.skill, planner_spec, float(cfg.env.success_threshold), device)
    baseline = _baseline(cfg, device)
    env = dict(cfg.env)
    rows = []
    for protocol in cfg.protocols:
        opts = with_goal(env, protocol, int(cfg.episodes))
        common = dict(steps=steps, device=device, seed=seed)
        for name, policy, state in (("hierarchy", noisy, "noisy"), ("hierarchy", estimated, "estimate"),
                                    ("heuristic", heuristic, "noisy")):
            rows.append({"policy": name, "protocol": protocol, "state": state,
                         **evaluate_hierarchy(policy, spec, opts, **common)})
        if baseline is not None:
            actor, bcfg = baseline
            rows.append({"policy": "baseline", "protocol": protocol, "state": "noisy",
                         **evaluate_flat(actor, bcfg.history_steps, bcfg.use_depth, opts, **common)})
    csv_path, md_path = write_table(rows, out)
    print(md_path.read_text())
    sweep = []
    for sigma_r, sigma_p in cfg.noise_sweep:
        opts = with_goal(env, "so3", int(cfg.episodes), object_rot_noise=float(sigma_r), object_pos_noise=float(sigma_p))
        sweep.append({"policy": "hierarchy", "sigma_r": sigma_r, "sigma_p": sigma_p,
                      **evaluate_hierarchy(noisy, spec, opts, steps=steps, device=device, seed=seed)})
        if baseline is not None:
            sweep.append({"policy": "baseline", "sigma_r": sigma_r, "sigma_p": sigma_p,
                          **evaluate_flat(baseline[0], baseline[1].history_steps, baseline[1].use_depth, opts,
                                          steps=steps, device=device, seed=seed)})  # fmt: skip
    if sweep:
        write_table([{**r, "protocol": "so3", "state": "noisy"} for r in sweep], out, name="sweep_noise")
    plt = pyplot(str(cfg.plots).lower())
    if plt is not None:
        if sweep:
            plot_sweep(plt, sweep, x="sigma_r", out=out / "sweep_noise.png", title="observation noise (σ_p = σ_r / 10)")
        if cfg.curve_runs:
            for key in cfg.curve_keys:
                plot_curves(plt, list(cfg.curve_runs), key=key, out=out / f"curve_{key.replace('/', '_')}.png")
    print(f"[dexhier] evaluate: {csv_path}, {md_path}")


if __name__ == "__main__":
    main()
