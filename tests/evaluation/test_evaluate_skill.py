"""``evaluate_skill`` (``dexhier.evaluation.evaluate_skill``): one tiny end-to-end run (random teacher and student, CPU)
and the figures of hand-made rollouts with known answers."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import torch
from helpers import has_gl
from helpers.stages import composed, typed
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from dexhier import keys
from dexhier.envs import RotationConfig
from dexhier.envs.rotation import AXES
from dexhier.evaluation.episodes import METRICS
from dexhier.evaluation.evaluate_skill import run_evaluate_skill
from dexhier.evaluation.skill_eval import (
    FIGURES,
    OBJECT_SETS,
    load_skills,
    object_sets,
    skill_env,
    skill_figures,
    world_axes,
)
from dexhier.modules import SkillAsPolicy
from dexhier.rotations import axis_angle_to_quat, quat_multiply
from dexhier.stages.skills import StudentSource, TeacherSource

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::FutureWarning", "ignore::DeprecationWarning")

AXIS_IDS, AXIS_LABELS = [0, 5], ["+x", "-z"]
OBJECTS = {"train": "cylinder_square", "held-out": "tiny_cube"}
SKILLS = ("teacher", "student", "hold")
STEPS, VIDEO_STEPS = 4, 2


def _compose(*overrides: str):
    return composed("evaluate_skill", *overrides)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory) -> Path:
    """One tiny run of the app: random teacher and student and the zero-action reference, 2 axes, 1
    object per set, 4 steps."""
    out = tmp_path_factory.mktemp("evaluate_skill")
    run_evaluate_skill(_compose(
        f"out_dir={out}", "progress=false", "plots=true", "hold=true", f"axes={AXIS_IDS}", f"episode_length={STEPS}",
        f"objects=[{','.join(OBJECTS.values())}]", f"video.steps={VIDEO_STEPS}", "video.width=64",
        "video.height=48", f"video.enabled={has_gl()}"))  # fmt: skip
    return out


def test_the_app_writes_a_row_per_skill_axis_and_object(evaluated):
    with open(evaluated / "skill.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(SKILLS) * len(AXIS_IDS) * len(OBJECTS)
    assert list(rows[0]) == ["skill", "split", "axis", "object", "episodes", *FIGURES]
    assert {(r["skill"], r["split"], r["axis"], r["object"]) for r in rows} == {
        (s, split, a, o) for s in SKILLS for a in AXIS_LABELS for split, o in OBJECTS.items()}
    for r in rows:
        assert 0.0 <= float(r["ttf_grasp"]) <= float(r["ttf"]) <= 1.0
        assert abs(float(r["speed_clipped"])) <= 0.5 + 1e-6
        assert math.isfinite(float(r["speed"])) and int(r["sim_faults"]) >= 0
        assert all(float(r[m]) >= 0.0 for m in METRICS)
        assert int(r["episodes"]) == (3 if r["object"] == "cylinder_square" else 1)  # its scales
    table = (evaluated / "skill.md").read_text()
    for skill in SKILLS:
        assert f"| {skill} | train | **train mean** |" in table
        assert f"| {skill} | held-out | **held-out mean** |" in table
    assert (evaluated / "skill.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if not has_gl():
        pytest.skip("no OpenGL backend for MuJoCo's renderer: install libegl1 and libgl1-mesa-dri, or libosmesa6")
    for skill in SKILLS:  # one rendered video per commanded axis, and a still of them all
        videos = sorted(p.name for p in evaluated.glob(f"skill_{skill}_*") if p.suffix != ".png")
        assert [v.rsplit(".", 1)[0] for v in videos] == sorted(f"skill_{skill}_{a}" for a in AXIS_LABELS), videos
        assert (evaluated / f"skill_{skill}_frames.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- the figures of hand-made rollouts ------------------------------------------------------------
DT, T = 0.05, 10


def _world(omega: torch.Tensor, axis: int, *, end: int | None = None, fault: bool = False,
           sag: int | None = None) -> TensorDict:
    """A rollout ``[1, T]`` of one world whose object turns at ``omega[t]`` (rad/s, world frame)
    in step t, commanded ``axis``; the episode ends at step index ``end`` by a drop (or a fault).
    The object sits at its start height, 3 cm lower from the end of step index ``sag`` on.
    Every step's rotate reward is 0.1; the torque is 2 in the first episode, 100 after it."""
    omega = omega.expand(T, 3)
    quats = [torch.tensor([1.0, 0.0, 0.0, 0.0])]
    for w in omega:
        quats.append(quat_multiply(axis_angle_to_quat(w * DT), quats[-1]))
    q = torch.stack(quats)
    flag = torch.zeros(T, 1, dtype=torch.bool)
    done, terminated, faults = flag.clone(), flag.clone(), torch.zeros(T, 1, dtype=torch.long)
    torque = torch.full((T, 1), 2.0)
    if end is not None:
        done[end] = True
        (faults if fault else terminated)[end] = 1
        torque[end + 1:] = 100.0
        if fault:
            torque[end] = 50.0  # computed from a broken state: left out
    info = {"rotate_reward": torch.full((T, 1), 0.1), "sim_faults": faults,
            **{m: torch.ones(T, 1) for m in METRICS}, "torque": torque}  # fmt: skip
    z = torch.full((T + 1,), 0.58)
    if sag is not None:
        z[sag + 1:] -= 0.03
    pos = torch.stack([torch.zeros(T + 1), torch.zeros(T + 1), z], dim=-1)
    return TensorDict({"object_pos": pos[:-1], "object_quat": q[:-1], "rot_axis": AXES[axis].expand(T, 3),
                       "next": {"object_pos": pos[1:], "object_quat": q[1:], "done": done, "terminated": terminated,
                                "info": info}},
                      batch_size=[T]).unsqueeze(0)  # fmt: skip


def _figures(*worlds: TensorDict) -> dict:
    return skill_figures(torch.cat(worlds), control_dt=DT, angvel_clip=0.5)


Z, X = torch.tensor([0.0, 0.0, 1.0]), torch.tensor([1.0, 0.0, 0.0])


@pytest.mark.parametrize("omega,axis,clipped,speed", [
    (0.3 * Z, 4, 0.3, 0.3),     # +z at 0.3 rad/s, commanded +z
    (0.3 * Z, 5, -0.3, -0.3),   # the opposite axis: negative
    (0.8 * X, 0, 0.5, 0.8),     # above the clip
    (0.8 * X, 1, -0.5, -0.8),
    (0.8 * X, 4, 0.0, 0.0),     # about another axis: no progress
])
def test_speed_about_the_commanded_axis(omega, axis, clipped, speed):
    row = _figures(_world(omega, axis))
    assert row["speed_clipped"] == pytest.approx(clipped, abs=1e-5)
    assert row["speed"] == pytest.approx(speed, abs=1e-5)
    assert row["ttf"] == 1.0 and row["rotate_reward"] == pytest.approx(1.0) and row["sim_faults"] == 0


def test_a_drop_at_step_k_ends_the_held_steps():
    k = 4  # the 4th step (index 3) ends with the object out of the hand, spinning fast
    omega = torch.where(torch.arange(T)[:, None] < k - 1, 0.3 * Z, 5.0 * Z)
    row = _figures(_world(omega, 4, end=k - 1))
    assert row["ttf"] == pytest.approx((k - 1) / T)
    assert row["speed"] == pytest.approx(0.3, abs=1e-5) and row["speed_clipped"] == pytest.approx(0.3, abs=1e-5)
    assert row["rotate_reward"] == pytest.approx(0.1 * (k - 1))
    assert row["torque"] == pytest.approx(2.0)  # the first episode's steps, the drop's included


def test_time_in_the_grasp_ends_where_the_object_first_sinks_below_its_start():
    """The object sinks 3 cm in step index 2 and falls off the hand in step index 6: TTF counts
    6 held steps, the time in the grasp 2 (HORA's episode would have ended at the sag)."""
    row = _figures(_world(0.3 * Z, 4, end=6, sag=2))
    assert row["ttf"] == pytest.approx(6 / T) and row["ttf_grasp"] == pytest.approx(2 / T)
    assert row["reward_out_of_grasp"] == pytest.approx(4 / 6)  # 4 of the 6 held steps' rewards
    held_throughout = _figures(_world(0.3 * Z, 4))
    assert held_throughout["ttf_grasp"] == 1.0 and held_throughout["reward_out_of_grasp"] == 0.0
    turned_back = _world(0.3 * Z, 4, end=6, sag=2)
    turned_back.get(("next", "info", "rotate_reward"))[0, 2:] = -0.1  # the wrong way once out of the grasp
    assert _figures(turned_back)["reward_out_of_grasp"] == 0.0  # only what the rotation earned counts
    # pooled over the episodes: 4 of 16 rewarded steps after a sag
    assert _figures(_world(0.3 * Z, 4, end=6, sag=2), _world(0.3 * Z, 4))["reward_out_of_grasp"] == pytest.approx(4 / 16)
    # a 3 cm sag is within a 4 cm band: still in the grasp
    assert skill_figures(_world(0.3 * Z, 4, sag=2), control_dt=DT, angvel_clip=0.5, grasp_sag=0.04)["ttf_grasp"] == 1.0


def test_a_fault_ends_the_episode_and_its_step_is_left_out():
    row = _figures(_world(0.3 * Z, 4, end=1, fault=True))
    assert row["ttf"] == pytest.approx(1 / T) and row["sim_faults"] == 1
    assert row["torque"] == pytest.approx(2.0)


def test_worlds_pool_their_held_steps_and_average_their_ttf():
    full, dropped = _world(0.3 * Z, 4), _world(0.3 * Z, 5, end=3)  # 10 held at +0.3, 3 at -0.3
    row = _figures(full, dropped)
    assert row["speed"] == pytest.approx((10 * 0.3 - 3 * 0.3) / 13, abs=1e-5)
    assert row["ttf"] == pytest.approx((1.0 + 0.3) / 2) and row["episodes"] == 2
    assert row["rotate_reward"] == pytest.approx((1.0 + 0.3) / 2)


def test_no_held_step_gives_nan_speeds():
    row = _figures(_world(0.3 * Z, 4, end=0))
    assert row["ttf"] == 0.0 and math.isnan(row["speed"]) and math.isnan(row["speed_clipped"])
    assert math.isnan(row["reward_out_of_grasp"])


# -- the run's layout -------------------------------------------------------------------------------
def test_worlds_cover_every_axis_and_variant_pair_evenly():
    axes, variants, reps = [0, 3, 5], 4, 2
    ids = world_axes(axes, variants, reps)
    pairs = [(int(a), i % variants) for i, a in enumerate(ids)]  # BatchedSim: variant = world mod V
    assert len(ids) == len(axes) * variants * reps
    assert all(pairs.count((a, v)) == reps for a in axes for v in range(variants))
    with pytest.raises(ValueError, match="distinct axis ids"):
        world_axes([0, 6], variants, reps)


def test_object_sets_keep_the_chosen_objects_and_refuse_strays():
    assert object_sets(["train", "held-out"], ["tennis_ball", "lemon"]) == {
        "train": ("tennis_ball",), "held-out": ("lemon", "tennis_ball")}
    with pytest.raises(ValueError, match="in none of"):
        object_sets(["train"], ["lemon"])
    with pytest.raises(ValueError, match="keeps no object"):
        object_sets(["train", "held-out"], ["lemon"])
    with pytest.raises(ValueError, match="choose one or more"):
        object_sets(["validation"], None)


def test_full_preset_runs_hora_episodes_on_both_whole_sets():
    cfg = typed("evaluate_skill", "preset=full")
    assert cfg.device == "cuda" and cfg.env.episode_length == 400 and not cfg.env.stagger_episodes and cfg.hold
    assert cfg.env.joint_noise == 0.005 and list(cfg.axes) == list(range(6))
    assert object_sets(list(cfg.object_sets), cfg.objects) == OBJECT_SETS
    assert typed("evaluate_skill", "episode_length=7").env.episode_length == 7  # the env follows the top key
    with pytest.raises(ValueError, match="env.num_worlds is set by the stage .episodes_per_variant"):
        typed("evaluate_skill", "+env.num_worlds=8")


def test_a_null_checkpoint_skips_its_skill_and_none_left_raises():
    slots = {"teacher": TeacherSource(), "student": StudentSource()}
    with pytest.raises(ValueError, match="no skill to evaluate"):
        load_skills(slots, device=torch.device("cpu"))
    assert [s.name for s in load_skills(slots, device=torch.device("cpu"), hold=True)] == ["hold"]


def test_the_hold_reference_keeps_the_joint_targets_of_the_grasp():
    (hold,) = load_skills({"teacher": TeacherSource(), "student": StudentSource()}, device=torch.device("cpu"), hold=True)
    stack = skill_env(RotationConfig(), hold, ["cylinder_square"], 4, device=torch.device("cpu"), seed=0)
    try:
        td = stack.reset()
        grasp = td.get(keys.JOINT_TARGET).clone()
        policy = SkillAsPolicy(hold.module)
        targets = []
        for _ in range(3):
            td = policy(td)
            assert torch.equal(td.get(keys.ACTION), torch.zeros(4, 16))
            td = step_mdp(stack.step(td))
            targets.append(td.get(keys.JOINT_TARGET).clone())
        # the first step clamps the grasp's targets to the joint limits (a cached grasp may sit a
        # hair outside them); after that they do not move
        assert torch.allclose(targets[0], grasp, atol=5e-3)
        assert torch.equal(targets[1], targets[0]) and torch.equal(targets[2], targets[0])
        assert not torch.equal(td.get(keys.JOINT_POS), targets[0])  # the hand still moves under the object's load
    finally:
        stack.close()


def test_the_demo_preset_evaluates_the_teacher_of_record_alone_on_the_cpu(tmp_path, monkeypatch):
    """``preset=demo`` (what a fresh install runs to see the shipped skill): the teacher is loaded by
    its record name, the student is skipped, one training and one held-out object."""
    from dexhier.training.legs import main as leg_main

    cfg = typed("evaluate_skill", "preset=demo")
    assert cfg.device == "cpu" and cfg.teacher.checkpoint == "teacher" and cfg.student.checkpoint is None
    assert not cfg.teacher.allow_untrained and not cfg.student.allow_untrained
    sets = object_sets(list(cfg.object_sets), list(cfg.objects))
    assert all(len(objects) == 1 for objects in sets.values()) and len(sets) == 2
    monkeypatch.setenv("DEXHIER_CHECKPOINTS", str(tmp_path / "records"))
    leg_main(["skill_teacher", "--minutes", "1", "--preset", "smoke", "--work", str(tmp_path / "leg")])
    out = tmp_path / "demo"
    run_evaluate_skill(_compose("preset=demo", f"out_dir={out}", "progress=false", "plots=false", "axes=[4]",
                                f"episode_length={STEPS}", f"video.steps={VIDEO_STEPS}", "video.width=64",
                                "video.height=48", f"video.enabled={has_gl()}"))  # fmt: skip
    with open(out / "skill.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {(r["skill"], r["split"], r["object"]) for r in rows} == {
        ("teacher", "train", "cylinder_square"), ("teacher", "held-out", "lemon")}
    if has_gl():
        assert sorted(p.name for p in out.glob("skill_teacher_*"))[0].startswith("skill_teacher_+z")
        from PIL import Image

        with Image.open(out / "skill_teacher_frames.png") as still:  # one axis: one row of frames
            assert still.size == (64 * cfg.video.sheet_columns, 48)
