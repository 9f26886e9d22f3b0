"""The paper's figures from whatever runs exist: Table I over seeds, Fig. 3's speed-up from
training curves, Fig. 6's collation of run folders (hand-made curves and runs, and one tiny
end-to-end ``evaluate.py`` over smoke checkpoints of two seeds)."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from helpers import EXPERIMENTS, ROOT
from helpers.stages import composed, typed

from dexhier.evaluation.episodes import METRICS
from dexhier.evaluation.fig3 import CurvesConfig, seed_mean_curve, training_curves
from dexhier.evaluation.fig6 import CollationConfig, collate_fig6, write_fig6
from dexhier.evaluation.paper import PAPER, paper_table, write_paper_table
from dexhier.evaluation.plots import pyplot
from dexhier.evaluation.runs import checkpoint_list
from dexhier.stages import run_stage
from dexhier.stages.baseline import BASELINE
from dexhier.stages.estimator import ESTIMATOR
from dexhier.stages.planner import PLANNER

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::FutureWarning", "ignore::DeprecationWarning")


def _run(folder: Path, stage: str, *, curve: list[tuple[int, float | None]] | None = None, noise=(0.05, 0.005),
         planner: dict | None = None, planner_checkpoint: str | None = None) -> Path:
    """A hand-made run folder: config.yaml as the trainer records it, curve.csv, latest.pt."""
    folder.mkdir(parents=True)
    config = {"stage": stage, "env": {"object_rot_noise": noise[0], "object_pos_noise": noise[1]}}
    if planner is not None:
        config["model"] = {"planner": planner}
    if stage == "train_estimator":
        config["planner_checkpoint"] = planner_checkpoint
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    (folder / "latest.pt").write_bytes(b"")
    if curve is not None:
        lines = ["iteration,frames,reward,episode_success"]
        lines += [f"{i},{f},0.0,{'None' if v is None else v}" for i, (f, v) in enumerate(curve)]
        (folder / "curve.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_the_speedup_is_the_ratio_of_agent_steps_to_first_reach_a_success(tmp_path):
    # ours: two seeds on different grids (the second is interpolated onto the first's frames and
    # cut to the range both cover), a row without a value; seed mean 0.5, 0.875, 0.875, 1.0
    _run(tmp_path / "ours0", "train_planner", curve=[(50, None), (100, 0.5), (200, 0.75), (300, 0.875), (400, 1.0)])
    _run(tmp_path / "ours1", "train_planner", curve=[(100, 0.5), (200, 1.0), (300, 0.875), (400, 1.0), (500, 1.0)])
    base = [(f, f / 3200) for f in range(200, 3201, 200)]  # reaches 1.0 at the end
    _run(tmp_path / "base0", "train_baseline", curve=base)
    _run(tmp_path / "base1", "train_baseline", curve=base)
    _run(tmp_path / "ours_mid", "train_planner", curve=[(100, 0.5)], noise=(0.1, 0.01))  # no baseline there
    cfg = CurvesConfig(hierarchy=(str(tmp_path / "ours*"),), baseline=(str(tmp_path / "base*"), str(tmp_path / "gone")))
    rows, missing = training_curves(cfg, out_dir=tmp_path / "out", plt=pyplot("true"))
    assert [(r["level"], r["hierarchy_steps"], r["baseline_steps"], r["speedup"]) for r in rows] == [
        ("0.85", 200.0, 2800.0, 14.0),  # ours at 200 (0.875); the baseline at 2800 (2720 / 3200 = 0.85 lies between)
        ("0.9 × baseline final (1.000)", 400.0, 3000.0, 7.5),  # 0.9 x 1.0: ours at 400, the baseline at 3000
    ]
    assert all((r["sigma_r"], r["hierarchy_seeds"], r["baseline_seeds"]) == (0.05, 2, 2) for r in rows)
    assert f"{tmp_path / 'gone'} (no curve.csv)" in "; ".join(missing)
    assert "baseline runs at σr=0.1 σp=0.01" in missing
    table = (tmp_path / "out" / "fig3_speedup.md").read_text()
    assert "| σr=0.05 σp=0.005 | 2, 2 | 0.85 | 200 | 2800 | 14.00× | ~8× |" in table
    for png in ("fig3_r0.05_p0.005.png", "fig3_r0.1_p0.01.png"):
        assert (tmp_path / "out" / png).read_bytes()[:4] == b"\x89PNG"
    frames, mean, std = seed_mean_curve([([100.0, 200.0], [0.5, 0.75]), ([100.0, 200.0], [0.5, 1.0])])
    assert list(mean) == [0.5, 0.875] and std[1] == pytest.approx(math.sqrt(2 * 0.125**2))
    _run(tmp_path / "wrong", "train_baseline", curve=base)
    with pytest.raises(ValueError, match="give train_planner run folders"):
        training_curves(CurvesConfig(hierarchy=(str(tmp_path / "wrong"),)), out_dir=tmp_path / "out", plt=None)


def _row(policy, state, seed, success, protocol="so3", energy=0.25):
    return {"policy": policy, "state": state, "protocol": protocol, "seed": seed, "success": success,
            **dict.fromkeys(METRICS, energy)}  # fmt: skip


def test_table1_is_the_mean_and_sample_std_over_seeds_beside_the_papers_numbers(tmp_path):
    rows = [_row("hierarchy", "noisy", 0, 0.75, energy=0.5), _row("hierarchy", "noisy", 1, 0.875, energy=1.0),
            _row("hierarchy", "estimate", 0, 0.5), _row("hierarchy", "estimate", 1, 0.625),
            _row("baseline", "noisy", 0, 0.5), _row("heuristic", "noisy", 0, 1.0),
            _row("hierarchy", "noisy", 0, 0.25, protocol="multi")]  # fmt: skip
    cell = {(r["protocol"], r["policy"], r["figure"]): r for r in paper_table(rows)}
    s1 = cell[("so3", "hierarchy", "success stage 1 %")]
    assert (s1["mean"], s1["seeds"], (s1["paper"], s1["paper_std"])) == (81.25, 2, PAPER["success"][("hierarchy", "noisy")])
    assert s1["std"] == pytest.approx(12.5 / math.sqrt(2))  # sample std of 75 and 87.5
    work = cell[("so3", "hierarchy", "Work ×10 (stage 1)")]
    assert work["mean"] == 7.5 and work["paper"] == 0.22  # printed ×10, as the paper
    assert cell[("so3", "baseline", "success stage 1 %")]["std"] is None  # one seed: no std
    assert cell[("so3", "baseline", "success stage 2 %")]["mean"] is None
    assert cell[("multi", "hierarchy", "success stage 1 %")]["paper"] is None  # the paper's figures are SO(3)'s
    _, md = write_paper_table(rows, tmp_path, missing={"baseline/estimate": "baseline_estimator_checkpoint"})
    text = md.read_text()
    assert "## SO(3) goals: hierarchy 2 seeds, baseline 1 seed" in text
    assert "| success stage 1 % | 81.25 ± 8.84 | 88.25 ± 1.28 | 50.00 | 87.34 |" in text
    assert "| success stage 2 % | 56.25 ± 8.84 | 75.24 ± 1.27 | — | 52.32 |" in text
    assert "baseline/estimate (needs baseline_estimator_checkpoint)" in text
    with open(tmp_path / "table1.csv", newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 2 * 2 * 7  # protocols x policies x figures
    assert checkpoint_list("planner", option="x") == ["planner"] and checkpoint_list(None, option="x") == []
    with pytest.raises(ValueError, match="planner_checkpoint must be"):
        checkpoint_list([None], option="planner_checkpoint")


TOP = {"inputs": "proprioception", "use_residual": True, "use_skill_feedback": True}


def test_fig6_collates_the_runs_that_exist_and_lists_the_missing_ones(tmp_path):
    bare = {**TOP, "use_residual": False, "use_skill_feedback": False}
    runs = {"bare0": bare, "bare1": bare, "full0": TOP, "history0": {**TOP, "inputs": "history"},
            "nores_fb": {**TOP, "use_residual": False}}  # fmt: skip
    for name, planner in runs.items():
        _run(tmp_path / "planners" / name, "train_planner", planner=planner)
    _run(tmp_path / "estimators" / "full0", "train_estimator", planner_checkpoint=str(tmp_path / "planners" / "full0"))
    _run(tmp_path / "estimators" / "bare0", "train_estimator",
         planner_checkpoint=str(tmp_path / "planners" / "bare0" / "latest.pt"))  # fmt: skip
    success = {("bare0", None): 0.5, ("bare1", None): 0.75, ("bare0", "bare0"): 0.25, ("full0", None): 0.875,
               ("full0", "full0"): 0.625, ("history0", None): 0.375, ("nores_fb", None): 0.125}  # fmt: skip
    calls = []

    def evaluate(planner: Path, estimator: Path | None) -> float:
        calls.append((planner.parent.name, estimator))
        return success[(planner.parent.name, None if estimator is None else estimator.parent.name)]

    cfg = CollationConfig(planner_runs=(str(tmp_path / "planners" / "*"), str(tmp_path / "nowhere" / "*")),
                          estimator_runs=(str(tmp_path / "estimators" / "*"),))  # fmt: skip
    tables, missing = collate_fig6(cfg, evaluate)
    ablation = {r["row"]: r for r in tables["ablation"]}
    assert list(ablation) == ["no residual, no feedback", "residual", "residual + feedback", "feedback, no residual"]
    bare_row = ablation["no residual, no feedback"]
    assert (bare_row["stage1_mean"], bare_row["stage1_seeds"], bare_row["stage2_mean"], bare_row["stage2_seeds"]) == (
        62.5, 2, 25.0, 1)
    assert bare_row["stage1_std"] == pytest.approx(25 / math.sqrt(2))
    assert (bare_row["paper_stage1"], bare_row["paper_stage2"]) == PAPER["ablation"]["no residual, no feedback"]
    assert ablation["residual"]["stage1_seeds"] == 0 and ablation["residual + feedback"]["stage2_mean"] == 62.5
    ladder = {r["row"]: r for r in tables["ladder"]}
    assert [ladder[k]["stage1_mean"] for k in ladder] == [None, None, 37.5, None, 87.5]  # history and the top rung
    text = "\n".join(missing)
    assert f"{tmp_path / 'nowhere' / '*'} (matches no folder)" in text
    assert "Fig. 6 ablation 'residual': no train_planner run with use_residual=true, use_skill_feedback=false" in text
    for rung in ("quat_diff", "position", "plan_actions"):
        assert f"Fig. 6 ladder '{rung}': no train_planner run" in text, rung
    assert f"Fig. 6 ablation 'no residual, no feedback' stage 2: no estimator run for {tmp_path / 'planners' / 'bare1'}" in text
    assert "ladder 'history' stage 2" in text and "'proprioception' stage 2" not in text
    assert len(calls) == len(runs) + 2  # each planner once per stage it has, whatever cells it fills
    written = write_fig6(tables, missing, out_dir=tmp_path / "out", plt=pyplot("true"), protocol="so3")
    assert {p.name for p in written} == {f"fig6_{f}.{e}" for f in ("ablation", "ladder") for e in ("csv", "md", "png")}
    md = (tmp_path / "out" / "fig6_ablation.md").read_text()
    assert "| no residual, no feedback | 2, 1 | 62.50 ± 17.68 | 25.00 | 76.37 | 58.12 |" in md
    assert "| residual | 0, 0 | — | — | 83.63 | 68.84 |" in md and "'residual': no train_planner run" in md
    assert "ladder" not in md.split("Missing:")[1]  # each figure lists its own cells (and the runs not found)


def _stage_cfg(stage: str, out: Path, *overrides: str):
    return composed(stage, f"out_dir={out}", "logger=csv", "progress=false", *overrides)


def compose_eval(*overrides: str):
    return typed("evaluate", *overrides)


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory) -> Path:
    """Smoke planner (untrained skill) and baseline runs of seeds 0 and 1: planner0, baseline1, …"""
    runs = tmp_path_factory.mktemp("smoke_runs")
    for seed in (0, 1):
        run_stage(_stage_cfg("train_planner", runs / f"planner{seed}", f"seed={seed}"), PLANNER)
        run_stage(_stage_cfg("train_baseline", runs / f"baseline{seed}", f"seed={seed}"), BASELINE)
    return runs


def test_evaluate_makes_every_figure_from_smoke_runs_of_two_seeds(smoke_runs, tmp_path):
    out, runs = tmp_path / "eval", smoke_runs
    cmd = [sys.executable, str(EXPERIMENTS / "evaluate.py"), f"out_dir={out}", "episodes=2", "episode_length=3",
           "protocols=[so3]", "progress=false", "plots=true", "video.enabled=false", "allow_untrained=false",
           "sweeps.noise.enabled=false", "sweeps.physics.enabled=false", "sweeps.objects.enabled=false",
           f"planner_checkpoint=[{runs / 'planner0'},{runs / 'planner1'}]",
           f"baseline_checkpoint=[{runs / 'baseline0'},{runs / 'baseline1'}]",
           f"training_curves.hierarchy=[{runs / 'planner*'}]", f"training_curves.baseline=[{runs / 'baseline*'}]",
           f"fig6.planner_runs=[{runs / 'planner*'}]"]  # fmt: skip
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-3000:]
    table1 = (out / "table1.md").read_text()
    assert "## SO(3) goals: hierarchy 2 seeds, baseline 2 seeds" in table1
    assert "hierarchy/estimate (needs estimator_checkpoint)" in table1  # no estimator given: listed, not zeroed
    assert "baseline/estimate (needs baseline_estimator_checkpoint)" in table1
    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted((r["policy"], r["seed"]) for r in rows) == sorted(
        (p, s) for p in ("hierarchy", "heuristic", "baseline") for s in ("0", "1"))
    assert (out / "fig3_speedup.md").exists() and (out / "fig3_speedup.csv").exists()
    fig6 = (out / "fig6_ladder.md").read_text()
    assert "| proprioception | 2, 0 |" in fig6 and "ladder 'quat_diff': no train_planner run" in fig6
    assert (out / "fig6_ablation.png").read_bytes()[:4] == b"\x89PNG"


def test_checkpoint_options_take_one_checkpoint_per_seed_and_nothing_given_is_missing():
    import torch

    from dexhier.evaluation.contenders import build_contenders, checkpoint_lists, seed_count

    cfg = compose_eval
    assert seed_count(cfg()) == 1 and seed_count(cfg("allow_untrained=false")) == 0  # smoke: one untrained seed
    assert seed_count(cfg("planner_checkpoint=[a,b]", "baseline_checkpoint=[c,d,e]")) == 3
    assert checkpoint_lists(cfg("planner_checkpoint=planner"))["planner_checkpoint"] == ["planner"]  # a record name
    with pytest.raises(ValueError, match="one estimator_checkpoint per planner_checkpoint entry"):
        checkpoint_lists(cfg("planner_checkpoint=[a,b]", "estimator_checkpoint=[c]"))
    built, missing = build_contenders(cfg("allow_untrained=false"), torch.device("cpu"))
    assert built == {} and missing == {
        "hierarchy/noisy": "planner_checkpoint", "hierarchy/estimate": "planner_checkpoint",
        "heuristic/noisy": "planner_checkpoint", "heuristic/estimate": "planner_checkpoint",
        "baseline/noisy": "baseline_checkpoint", "baseline/estimate": "baseline_checkpoint"}


def test_the_checkpoints_of_record_are_named_in_the_configs(smoke_runs, tmp_path, monkeypatch):
    import shutil

    import torch

    from dexhier.evaluation.contenders import build_contenders
    from dexhier.evaluation.runs import expand_runs

    for name, run in (("planner", "planner0"), ("baseline", "baseline0")):
        shutil.copytree(smoke_runs / run, tmp_path / "records" / name)
    monkeypatch.setenv("DEXHIER_CHECKPOINTS", str(tmp_path / "records"))
    monkeypatch.chdir(tmp_path)  # no folder named like a record here
    cfg = compose_eval("planner_checkpoint=planner", "baseline_checkpoint=[baseline]", "allow_untrained=false")
    built, missing = build_contenders(cfg, torch.device("cpu"))
    assert set(built) == {"hierarchy/noisy", "heuristic/noisy", "baseline/noisy"} and set(missing) == {
        "hierarchy/estimate", "heuristic/estimate", "baseline/estimate"}
    assert expand_runs(["planner", "baseline"], needs="curve.csv") == (
        [tmp_path / "records" / "planner", tmp_path / "records" / "baseline"], [])
    cfg = ESTIMATOR.config_from(_stage_cfg("train_estimator", tmp_path / "est", "planner_checkpoint=null",
                                           "baseline_checkpoint=baseline"))  # fmt: skip
    parts = ESTIMATOR.build(cfg, torch.device("cpu"))
    try:
        assert set(parts.modules) == {"estimator", "actor"} and not parts.modules["estimator"].config.use_skill_feedback
    finally:
        parts.env.close()
    with pytest.raises(FileNotFoundError, match="checkpoint of record 'estimator'"):
        build_contenders(compose_eval("planner_checkpoint=planner", "estimator_checkpoint=estimator"), torch.device("cpu"))

