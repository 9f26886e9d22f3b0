"""Evaluation extras: stage-2 rows for the heuristic and the baseline, the three robustness
sweeps (CSV + PNG), the rollout GIF, and the pieces behind them (CPU, tiny runs)."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import EXPERIMENTS, ROOT, has_gl
from helpers.stages import composed, typed
from tensordict import TensorDict

from dexhier.config import dataclass_from
from dexhier.envs import RandomizationConfig
from dexhier.envs.objects import HELDOUT_OBJECTS
from dexhier.evaluation.episodes import METRICS, episode_figures
from dexhier.evaluation.plots import plot_sweep, pyplot
from dexhier.evaluation.sweeps import (
    PhysicsSweepConfig,
    SweepsConfig,
    object_levels,
    physics_levels,
    scaled_randomization,
)
from dexhier.evaluation.tables import write_stage_table
from dexhier.modules import (
    EstimateFedActor,
    EstimatorConfig,
    FromScratchConfig,
    HeuristicPlanner,
    PlannerStateHeuristic,
    StateEstimator,
    make_from_scratch_actor,
)
from dexhier.rotations import axis_angle_to_quat
from dexhier.stages import run_stage
from dexhier.stages.baseline import BASELINE, load_baseline
from dexhier.stages.estimator import ESTIMATOR, EstimatorOptions

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::FutureWarning", "ignore::DeprecationWarning")

VIDEO_STEPS = 4
SWEEP_LEVELS = {"noise": 2, "physics": 2, "objects": 2}
SWEEP_CONTENDERS = ("hierarchy", "heuristic", "baseline")


def _compose(*overrides: str):
    return typed("evaluate", *overrides)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory) -> Path:
    """One tiny end-to-end ``evaluate.py`` run (2 worlds x 3 steps per row, smoke networks)."""
    out = tmp_path_factory.mktemp("evaluate")
    cmd = [sys.executable, str(EXPERIMENTS / "evaluate.py"), f"out_dir={out}", "episodes=2", "episode_length=3",
           "protocols=[so3]", "progress=false", f"video.steps={VIDEO_STEPS}", "video.width=64", "video.height=48",
           f"video.enabled={has_gl()}", "plots=true"]  # fmt: skip
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return out


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_table_has_stage2_rows_for_heuristic_and_baseline(evaluated):
    table = (evaluated / "results.md").read_text()
    for policy in ("hierarchy", "heuristic", "baseline"):
        for state in ("noisy", "estimate"):
            assert f"| {policy} | so3 | {state} |" in table, (policy, state)
    side_by_side = (evaluated / "results_stages.md").read_text()
    for policy in ("hierarchy", "heuristic", "baseline"):
        line = next(row for row in side_by_side.splitlines() if row.startswith(f"| {policy} | so3 |"))
        assert "—" not in line, line  # both stages filled in


@pytest.mark.parametrize("name", sorted(SWEEP_LEVELS))
def test_sweep_writes_csv_and_png_with_a_row_per_level_and_contender(evaluated, name):
    rows = _rows(evaluated / f"sweep_{name}.csv")
    assert len(rows) == SWEEP_LEVELS[name] * len(SWEEP_CONTENDERS)
    assert {r["policy"] for r in rows} == set(SWEEP_CONTENDERS) and {r["state"] for r in rows} == {"noisy"}
    assert len({r["level"] for r in rows}) == SWEEP_LEVELS[name]
    assert all(0.0 <= float(r["success"]) <= 1.0 for r in rows)
    png = evaluated / f"sweep_{name}.png"
    assert png.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if name == "noise":
        assert {float(r["sigma_r"]) for r in rows} == {0.0, 0.15}
    if name == "physics":
        nominal = next(r for r in rows if float(r["range_scale"]) == 0.0)
        assert nominal["mass"] == "0.13..0.13" and float(nominal["push_scale"]) == 0.0
    if name == "objects":
        held = next(r for r in rows if r["level"] == "heldout")
        assert held["objects"].split("+") == list(HELDOUT_OBJECTS)


def test_rollout_video_has_one_frame_per_step(evaluated):
    if not has_gl():
        pytest.skip("no OpenGL backend for MuJoCo's renderer: install libegl1 and libgl1-mesa-dri, or libosmesa6")
    videos = list(evaluated.glob("rollout.*"))
    assert [v.name for v in videos] in (["rollout.mp4"], ["rollout.gif"])
    if videos[0].suffix == ".gif":
        from PIL import Image

        with Image.open(videos[0]) as gif:
            assert gif.n_frames == VIDEO_STEPS
    else:
        import imageio.v3 as iio

        assert sum(1 for _ in iio.imiter(videos[0])) == VIDEO_STEPS


def test_physics_levels_scale_the_ranges_about_their_centres():
    cfg = PhysicsSweepConfig(levels=(0.0, 1.0, 2.0))
    base = RandomizationConfig(mass=(0.01, 0.25), friction=(0.3, 3.0), kp=(2.9, 3.1), kd=(0.09, 0.11), com_offset=0.01,
                               push_scale=2.0)  # fmt: skip
    same = scaled_randomization(base, cfg, 1.0)
    assert same["mass"] == pytest.approx([0.01, 0.25]) and same["push_scale"] == 2.0
    assert scaled_randomization(base, cfg, 0.0)["kp"] == pytest.approx([3.0, 3.0])
    with pytest.warns(UserWarning, match="clipped to the floor"):
        wide = scaled_randomization(base, cfg, 2.0)
    assert wide["mass"] == pytest.approx([0.005, 0.37]) and wide["kd"] == pytest.approx([0.08, 0.12])
    assert [lv.value for lv in physics_levels(cfg, base)] == [0.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="enabled=true"):
        scaled_randomization(RandomizationConfig(enabled=False), cfg, 1.0)
    with pytest.raises(ValueError, match="unknown"):
        PhysicsSweepConfig(fields=("mass", "gravity"))


def test_sweep_config_rejects_typos_and_full_preset_sweeps_each_heldout_object():
    with pytest.raises(ValueError, match="no option"):
        dataclass_from(SweepsConfig, {"noise": {"levelz": [[0.0, 0.0]]}})
    with pytest.raises(ValueError, match="groups is empty"):
        object_levels(dataclass_from(SweepsConfig, {"objects": {"groups": {}}}).objects)
    cfg = _compose("preset=full")
    groups = cfg.sweeps.objects.groups
    assert groups["heldout"] == HELDOUT_OBJECTS and all(groups[o] == (o,) for o in HELDOUT_OBJECTS)
    assert cfg.video.steps == 200


def test_figures_count_each_worlds_first_episode_only():
    # world 0 drops at step 2 and its next episode succeeds at step 4; world 1 reaches its goal
    # at step 1, which ends its episode (terminate_on_success), and its next episode drops at
    # step 3; world 2 faults at step 3 (rewound near its goal); world 3 never succeeds
    n, t = 4, 6
    done = torch.zeros(n, t, 1, dtype=torch.bool)
    terminated = torch.zeros(n, t, 1, dtype=torch.bool)
    success = torch.zeros(n, t, 1, dtype=torch.bool)
    faults = torch.zeros(n, t, 1, dtype=torch.long)
    dist = torch.linspace(1.0, 2.0, n * t).reshape(n, t, 1)
    done[0, 2], terminated[0, 2], success[0, 4] = True, True, True
    success[1, 1], done[1, 1], terminated[1, 1] = True, True, True
    done[1, 3], terminated[1, 3] = True, True
    done[2, 3], faults[2, 3], success[2, 3] = True, 1, True  # a fault truncates
    metric = torch.ones(n, t, 1)
    metric[2, 3] = 100.0  # computed from a broken state
    metric[0, 3:] = 50.0  # another episode's
    metric[1, 2:] = 50.0
    nxt = TensorDict({"done": done, "terminated": terminated, "success": success, "goal_distance": dist,
                      ("info", "sim_faults"): faults, **{("info", m): metric for m in METRICS}}, [n, t])
    row = episode_figures(nxt)
    assert row["success"] == 0.25  # world 1 only: its episode ended by success, no drop
    assert row["dropped"] == 0.25  # world 0 only
    assert row["sim_faults"] == 1
    expected = torch.stack([dist[0, 2], dist[1, 1], dist[2, 3], dist[3, 5]]).mean()
    assert row["final_distance"] == pytest.approx(float(expected))
    assert all(row[m] == pytest.approx(1.0) for m in METRICS)


def test_an_episode_ended_by_reaching_the_goal_counts_as_a_success_in_a_real_rollout():
    from tensordict.nn import TensorDictModule

    from dexhier.envs import ReorientConfig, ReorientEnv, SceneConfig

    env = ReorientEnv(ReorientConfig(num_worlds=3, scene=SceneConfig(objects=("tennis_ball",)), goal="single",
                                     success_threshold=0.3))  # fmt: skip
    td = env.reset()
    env._goal[0] = env.sim.object_pose()[1][0]  # world 0 starts at its goal: success (and the end) at step 1
    hold = TensorDictModule(lambda q: torch.zeros_like(q), in_keys=["joint_pos"], out_keys=["action"])
    data = env.rollout(4, hold, auto_reset=False, tensordict=td, break_when_any_done=False)
    nxt = data["next"]
    assert nxt["terminated"][0, 0, 0] and nxt["goal_reached"][0, 0, 0]
    assert not nxt["goal_reached"][0, 1:].any()  # the next episode drew a new goal, π/2 or π away
    row = episode_figures(nxt)
    assert row["success"] == pytest.approx(1 / 3) and row["dropped"] == 0.0


def test_evaluation_uses_the_eval_joint_noise_in_both_presets():
    # HORA's joint observation noise: 0.02 rad in training, 0.005 at evaluation
    for preset in ("smoke", "full"):
        assert _compose(f"preset={preset}").env.joint_noise == 0.005, preset


def test_plot_sweep_draws_numeric_and_categorical_levels(tmp_path):
    plt = pyplot("true")
    rows = [{"policy": p, "state": "noisy", "level": lv, "x": x, "success": s}
            for p in ("hierarchy", "baseline") for lv, x, s in (("a", 0.0, 0.5), ("b", 1.0, 0.2))]  # fmt: skip
    plot_sweep(plt, rows, out=tmp_path / "line.png", xlabel="x", title="t")
    plot_sweep(plt, [{**r, "x": None} for r in rows], out=tmp_path / "bars.png", xlabel="x", title="t")
    assert (tmp_path / "line.png").stat().st_size > 1000 and (tmp_path / "bars.png").stat().st_size > 1000


def test_stage_table_puts_stage_2_beside_stage_1(tmp_path):
    rows = [{"policy": "heuristic", "protocol": "so3", "state": "noisy", "success": 0.5},
            {"policy": "heuristic", "protocol": "so3", "state": "estimate", "success": 0.25},
            {"policy": "baseline", "protocol": "so3", "state": "noisy", "success": 1.0}]  # fmt: skip
    text = write_stage_table(rows, tmp_path).read_text()
    assert "| heuristic | so3 | 50.00 | 25.00 |" in text and "| baseline | so3 | 100.00 | — |" in text


def _pose_history(b: int, k: int, angle: float) -> torch.Tensor:
    return axis_angle_to_quat(torch.tensor([0.0, 0.0, angle]).expand(b, k, 3))


def test_planner_state_heuristic_reads_the_selected_state():
    goal = axis_angle_to_quat(torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]))
    hist = _pose_history(2, 6, 0.3)
    td = TensorDict({("history", "planner_state", "object_quat"): hist, "goal_quat": goal,
                     "object_quat_obs": torch.tensor([1.0, 0, 0, 0]).expand(2, 4)}, [2])  # fmt: skip
    heuristic = HeuristicPlanner(success_threshold=0.1)
    out = PlannerStateHeuristic(heuristic)(td.clone())
    direct = heuristic(TensorDict({"object_quat_obs": hist[:, -1], "goal_quat": goal}, [2]))
    assert torch.equal(out["plan", "axis"], direct["plan", "axis"])
    assert torch.equal(out["object_quat_obs"], td["object_quat_obs"])  # the env's observation is untouched


def _no_z_estimator(k: int = 6) -> StateEstimator:
    return StateEstimator(EstimatorConfig(pose_history=k, d_model=8, num_heads=2, num_layers=1, ff_dim=16,
                                          use_skill_feedback=False))  # fmt: skip


def test_estimate_fed_actor_swaps_the_pose_history_for_the_estimate():
    torch.manual_seed(0)
    b, k = 3, 6
    net_cfg = FromScratchConfig(history_steps=k, use_depth=False, hidden=(16,))
    actor = make_from_scratch_actor(net_cfg).eval()
    fed = EstimateFedActor(_no_z_estimator(k), actor, history_steps=k)
    assert ("skill", "z") not in fed.in_keys and ("skill", "z") not in fed.out_keys
    noisy_quat = _pose_history(b, k, 0.7)
    td = TensorDict({"joint_pos": torch.zeros(b, 16), "joint_target": torch.zeros(b, 16),
                     "object_pos_obs": torch.full((b, 3), 0.01), "object_quat_obs": _pose_history(b, 1, 0.1)[:, 0],
                     ("history", "joint_pos"): torch.zeros(b, k, 16), ("history", "joint_target"): torch.zeros(b, k, 16),
                     ("history", "object_pos_obs"): torch.zeros(b, k, 3), ("history", "object_quat_obs"): noisy_quat,
                     "goal_quat": _pose_history(b, 1, 1.0)[:, 0], "is_init": torch.ones(b, 1, dtype=torch.bool)},
                    [b])  # fmt: skip
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = fed(td.clone())
        manual = td.clone()
        manual["history", "object_pos_obs"] = out["history", "estimate", "object_pos"]
        manual["history", "object_quat_obs"] = out["history", "estimate", "object_quat"]
        expected = actor(manual)["action"]
        noisy_action = actor(td.clone())["action"]
    # an untrained estimator starts from (and holds) the current noisy observation
    assert torch.allclose(out["history", "estimate", "object_quat"][:, -1], td["object_quat_obs"], atol=1e-5)
    assert torch.allclose(out["action"], expected) and not torch.allclose(out["action"], noisy_action)
    assert torch.equal(out["history", "object_quat_obs"], noisy_quat)  # the env's history is untouched
    assert ("next", "estimate", "features") in out.keys(include_nested=True)
    assert out["next", "estimate", "features"].shape[-1] == 3 * 16 + 9  # f_t without z
    with pytest.raises(ValueError, match="pose history"):
        EstimateFedActor(_no_z_estimator(2), actor, history_steps=k)
    with pytest.raises(ValueError, match="reads the skill's z"):  # the hierarchy's estimator is no stand-in
        EstimateFedActor(StateEstimator(EstimatorConfig(d_model=8, num_heads=2, num_layers=1, ff_dim=16)), actor,
                         history_steps=k)  # fmt: skip


def _stage_cfg(stage: str, out: Path, *overrides: str):
    return composed(stage, f"out_dir={out}", "logger=csv", "progress=false", *overrides)


@pytest.fixture(scope="module")
def baseline_runs(tmp_path_factory) -> Path:
    """A smoke baseline and its own estimator, trained on its rollouts (train_estimator baseline_checkpoint=)."""
    runs = tmp_path_factory.mktemp("baseline_runs")
    run_stage(_stage_cfg("train_baseline", runs / "baseline"), BASELINE)
    run_stage(_stage_cfg("train_estimator", runs / "estimator", f"baseline_checkpoint={runs / 'baseline'}"), ESTIMATOR)
    return runs


def test_the_baselines_estimator_trains_on_its_rollouts_without_z(baseline_runs):
    state = torch.load(baseline_runs / "estimator" / "latest.pt", weights_only=True)
    assert set(state["modules"]) == {"estimator", "actor"}
    assert state["extra"]["estimator_spec"]["use_skill_feedback"] is False
    base = torch.load(baseline_runs / "baseline" / "latest.pt", weights_only=True)
    assert all(torch.equal(v, base["modules"]["actor"][k]) for k, v in state["modules"]["actor"].items())  # frozen
    row = state["curve"][-1]
    assert row["loss_pose"] >= 0 and 0 <= row["diverged"] <= 1


def test_evaluate_takes_the_baselines_own_estimator_and_lists_it_missing_otherwise(baseline_runs, tmp_path):
    from dexhier.evaluation.contenders import _baseline_estimator
    from dexhier.training.checkpoint import save_checkpoint

    cpu = torch.device("cpu")
    actor, _ = load_baseline(str(baseline_runs / "baseline"), cpu)
    cfg, own = _compose("allow_untrained=false"), str(baseline_runs / "estimator")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the estimator was trained on this very baseline: no warning
        est = _baseline_estimator(own, cfg, cpu, actor)
    assert not est.config.use_skill_feedback
    other = make_from_scratch_actor(load_baseline(str(baseline_runs / "baseline"), cpu)[1])
    with pytest.warns(UserWarning, match="another baseline"):
        _baseline_estimator(own, cfg, cpu, other)
    with pytest.warns(UserWarning, match="NO baseline stage-2"):
        assert _baseline_estimator(None, cfg, cpu, actor) is None
    # a hierarchy's estimator (reads z) is refused
    hier = StateEstimator(EstimatorConfig())
    save_checkpoint({"iteration": 1, "frames": 1, "config": {"stage": "train_estimator"}, "git": "x",
                     "modules": {"estimator": hier.state_dict(), "actor": actor.state_dict()},
                     "extra": {"estimator_spec": {"use_skill_feedback": True}}}, tmp_path, iteration=1)  # fmt: skip
    with pytest.raises(ValueError, match="hierarchy's estimator"):
        _baseline_estimator(str(tmp_path), cfg, cpu, actor)
    with pytest.raises(ValueError, match="no skill z"):
        EstimatorOptions(use_skill_feedback=True).resolved(skill_feedback=False)
    assert EstimatorOptions(use_skill_feedback=None).resolved(skill_feedback=True).use_skill_feedback
    assert not EstimatorOptions(use_skill_feedback=None).resolved(skill_feedback=False).use_skill_feedback


def test_the_estimator_stage_takes_one_policy(tmp_path):
    with pytest.raises(ValueError, match="give one"):
        ESTIMATOR.config_from(_stage_cfg("train_estimator", tmp_path, "planner_checkpoint=planner",
                                         "baseline_checkpoint=baseline"))  # fmt: skip


def test_missing_contenders_are_listed_under_the_table(tmp_path):
    rows = [{"policy": "hierarchy", "protocol": "so3", "state": "noisy", "success": 0.5,
             **dict.fromkeys(METRICS, 0.1)}]  # fmt: skip
    from dexhier.evaluation.tables import write_table

    _, md = write_table(rows, tmp_path, missing={"baseline/estimate": "baseline_estimator_checkpoint"})
    assert "Missing (not evaluated): baseline/estimate (needs baseline_estimator_checkpoint)" in md.read_text()
