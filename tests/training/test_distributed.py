"""Data-parallel training under torchrun, two gloo ranks on the CPU, the teacher and the planner.

The 2-rank runs record each rank's batches and its state after every update
(``distributed_run.py``): the ranks must hold the same state bit for bit after every update, and
one process that updates on the union of the two ranks' batches (the same config: the ranks
split its worlds and minibatches) must reach the same state to float rounding. Each minibatch
here is a whole batch, so the union's update does not depend on how a minibatch is drawn.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import EXPERIMENTS, ROOT
from helpers.stages import composed, typed
from tensordict import TensorDict

from dexhier import distributed
from dexhier.stages import STAGES, run_stage
from dexhier.stages.runner import rank_config
from dexhier.training.trainer import LoopConfig, _check_ranks_of, _Run

pytestmark = pytest.mark.filterwarnings(
    "ignore::UserWarning", "ignore::FutureWarning", "ignore::DeprecationWarning"
)

HERE = Path(__file__).resolve().parent
TORCHRUN = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2"]
# 8 worlds (4 a rank), horizon 8: a batch of 64 frames, one minibatch per epoch
COMMON = ("env.num_worlds=8", "ppo.minibatch_size=64", "checkpoint_every=2", "logger=csv", "progress=false",
          "check_ranks=true", "dist_timeout_minutes=2")  # fmt: skip
RUNS = {
    "train_skill_teacher": (*COMMON, "total_frames=256"),
    "train_planner": (*COMMON, "total_frames=128"),
}


def _torchrun(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [*TORCHRUN, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )


def _load(path: Path):
    return torch.load(path, weights_only=True)


def _load_batch(path: Path) -> TensorDict:
    saved = _load(path)
    return TensorDict(saved["data"], batch_size=saved["batch_size"])


def _flat(tree, name: str = "") -> dict[str, torch.Tensor]:
    if isinstance(tree, torch.Tensor):
        return {name: tree}
    items = (
        tree.items()
        if isinstance(tree, dict)
        else enumerate(tree)
        if isinstance(tree, list | tuple)
        else ()
    )
    return {k: v for key, value in items for k, v in _flat(value, f"{name}.{key}").items()}


def _recorded_run(stage: str, root: Path) -> Path:
    done = _torchrun(str(HERE / "distributed_run.py"), str(root / "record"), stage, f"out_dir={root / 'run'}",
                     *RUNS[stage])  # fmt: skip
    assert done.returncode == 0, done.stderr[-4000:]
    return root


@pytest.fixture(scope="module")
def teacher_run(tmp_path_factory) -> Path:
    return _recorded_run("train_skill_teacher", tmp_path_factory.mktemp("teacher"))


def _check_ranks_and_union(stage: str, root: Path) -> None:
    ranks = [root / "record" / f"rank{r}" for r in (0, 1)]
    updates = len(list(ranks[0].glob("state_*.pt")))
    assert updates == _load(root / "run" / "latest.pt")["iteration"] >= 2
    first = [_load_batch(r / "batch_0.pt") for r in ranks]
    assert not torch.equal(first[0]["action"], first[1]["action"])  # each rank its own seeds
    for i in range(updates):  # identical ranks after every update, every tensor of the learner
        a, b = (_flat(_load(r / f"state_{i}.pt")) for r in ranks)
        assert a.keys() == b.keys() and [k for k in a if not torch.equal(a[k], b[k])] == [], i
    cfg = typed(stage, f"out_dir={root / 'unused'}", *RUNS[stage])
    parts = STAGES[stage].build(cfg, torch.device("cpu"))  # one process, the worlds of both ranks
    try:
        initial = _load(ranks[0] / "initial.pt")
        parts.learner.load_state_dict(initial["learner"])
        for name, module in parts.modules.items():
            module.load_state_dict(initial["modules"][name])
        curve = _load(root / "run" / "latest.pt")["curve"]
        for i in range(updates):
            union = torch.cat([_load_batch(r / f"batch_{i}.pt") for r in ranks], dim=0)
            metrics = parts.learner.update(union)
            want = _flat(_load(ranks[0] / f"state_{i}.pt"))
            got = _flat({"learner": parts.learner.state_dict(),
                         "modules": {k: m.state_dict() for k, m in parts.modules.items()}})  # fmt: skip
            assert got.keys() == want.keys()
            for key in want:
                # Adam divides by the gradients' own scale: rounding moves a weight by a tiny share of the rate
                torch.testing.assert_close(
                    got[key], want[key], rtol=1e-4, atol=2e-5, msg=f"update {i}: {key}"
                )
            # the logged losses are the means over the ranks: the union's
            for key in ("loss_objective", "loss_critic"):
                assert curve[i][key] == pytest.approx(float(metrics[key]), rel=1e-4, abs=1e-6), (
                    i,
                    key,
                )
        moved = [k for k, v in _flat(initial["modules"]).items() if v.is_floating_point()
                 and not torch.equal(v, _flat(_load(ranks[0] / f"state_{updates - 1}.pt")["modules"])[k])]  # fmt: skip
        assert moved, "the updates changed nothing"
    finally:
        parts.env.close()


def test_teacher_ranks_stay_identical_and_equal_one_process_on_the_union(teacher_run):
    _check_ranks_and_union("train_skill_teacher", teacher_run)


def test_planner_ranks_stay_identical_and_equal_one_process_on_the_union(tmp_path):
    _check_ranks_and_union("train_planner", _recorded_run("train_planner", tmp_path))


def test_rank_0_alone_writes_the_checkpoints_the_curve_and_the_logs(teacher_run):
    record, out = teacher_run / "record", teacher_run / "run"
    assert (record / "rank0" / "writes.txt").read_text().split() == ["checkpoint", "curve"] * 2
    assert not (record / "rank1" / "writes.txt").exists()
    assert len(list((out / "csv").iterdir())) == 1  # one logger
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "csv", "curve.csv", "curve.json", "latest.pt",
                                                     "summary.json"]  # fmt: skip
    state = _load(out / "latest.pt")
    assert (
        state["world_size"] == 2
        and state["frames"] == 256
        and [r["frames"] for r in state["curve"]] == [64, 128, 192, 256]
    )
    assert '"ranks": 2' in (out / "summary.json").read_text()


def test_a_rank_that_dies_stops_the_job_and_the_resumed_run_is_exact(teacher_run, tmp_path):
    script = str(EXPERIMENTS / "train_skill_teacher.py")
    out, options = tmp_path / "killed", RUNS["train_skill_teacher"]
    crashed = _torchrun(
        script, f"out_dir={out}", *options, "crash_after_iteration=3"
    )  # rank 1 dies after it
    assert crashed.returncode != 0 and "exitcode  : 137" in crashed.stderr, crashed.stderr[-4000:]
    assert _load(out / "latest.pt")["iteration"] == 2
    resumed = _torchrun(script, f"out_dir={out}", *options, "resume=auto")
    assert resumed.returncode == 0, resumed.stderr[-4000:]
    whole, again = _load(teacher_run / "run" / "latest.pt"), _load(out / "latest.pt")
    assert whole["iteration"] == again["iteration"] == 4
    a, b = (
        _flat({k: whole[k] for k in ("modules", "learner")}),
        _flat({k: again[k] for k in ("modules", "learner")}),
    )
    assert a.keys() == b.keys() and [k for k in a if not torch.equal(a[k], b[k])] == []
    assert [r["reward"] for r in whole["curve"]] == [r["reward"] for r in again["curve"]]


def test_a_checkpoint_of_two_ranks_trains_on_in_one_process(teacher_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(teacher_run / "run", out)
    cfg = composed("train_skill_teacher", f"out_dir={out}", *RUNS["train_skill_teacher"], "total_frames=320",
                   "resume=auto")  # fmt: skip
    with pytest.warns(UserWarning, match="written by 2 rank.*resumes on 1"):
        result = run_stage(cfg, STAGES["train_skill_teacher"])
    assert result.iterations == 5 and _load(out / "latest.pt")["world_size"] == 1


def test_a_checkpoint_whose_batch_had_other_frames_is_refused_with_the_reason():
    run = _Run(
        LoopConfig(total_frames=640, checkpoint_every=2, out_dir="unused"),
        frames_per_batch=64,
        config={},
    )
    each = {
        "iteration": 2,
        "frames": 256,
        "world_size": 2,
    }  # 2 ranks of 8 worlds each (rank_worlds=each)
    with pytest.raises(ValueError, match=r"written by 2 rank\(s\) whose batch held 128 frames.*holds 64.*"
                                         r"\(rank_worlds=each\) resumes on 2 rank"):  # fmt: skip
        _check_ranks_of(each, run, "latest.pt")
    _check_ranks_of(
        {"iteration": 2, "frames": 128, "world_size": 1}, run, "latest.pt"
    )  # one process's: fits


def test_the_ranks_split_the_worlds_and_the_minibatches():
    cfg = typed("train_skill_teacher", "env.num_worlds=8", "ppo.minibatch_size=32")
    mine = rank_config(cfg, 2)
    assert (mine.env.num_worlds, mine.ppo.minibatch_size, mine.ppo.lr) == (4, 16, cfg.ppo.lr)
    assert (mine.env.first_world, rank_config(cfg, 2, 1).env.first_world) == (0, 4)
    assert (
        rank_config(cfg, 1) is cfg
        and rank_config(dataclasses.replace(cfg, rank_worlds="each"), 2).env.num_worlds == 8
    )
    with pytest.raises(
        ValueError,
        match=r"multiple of 3; not so: env.num_worlds=8, ppo.minibatch_size=32.*rank_worlds=each",
    ):
        rank_config(cfg, 3)
    with pytest.raises(ValueError, match="rank_worlds='half'"):
        dataclasses.replace(cfg, rank_worlds="half")


def test_the_helpers_reduce_over_two_gloo_ranks():
    done = _torchrun(str(HERE / "distributed_checks.py"))
    assert done.returncode == 0 and done.stdout.count("checks passed") == 2, done.stderr[-4000:]


def test_without_torchrun_every_helper_leaves_its_input_as_it_is():
    assert not distributed.launched() and distributed.world_size() == 1 and distributed.is_main()
    assert (
        distributed.init("cpu", timeout_minutes=1) == torch.device("cpu")
        and not distributed.initialised()
    )
    x = torch.tensor([1.0, 2.0])
    assert distributed.all_reduce_sum_(x) is x and x.tolist() == [1.0, 2.0]
    assert distributed.rank_seed(5) == 5 and distributed.rank0_decides(False) is False
    assert distributed.mean_over_ranks({"loss": x[0]}) == {"loss": x[0]}
    net = torch.nn.Linear(2, 1)
    grads = distributed.AveragedGradients(
        torch.optim.SGD(net.parameters(), lr=0.1), net.parameters()
    )
    net(x).sum().backward()
    grads.zero_()
    assert (
        grads.flat is None and net.weight.grad is None
    )  # optimizer.zero_grad(set_to_none=True), as before


def test_the_ranks_shares_of_the_worlds_hold_the_object_variants_of_one_env():
    """With ``rank_worlds=split`` rank r's worlds are worlds r·share… of one env: their variants too."""
    from dexhier.envs import RotationEnv

    cfg = typed("train_skill_teacher", "env.num_worlds=8", "ppo.minibatch_size=32")
    whole = RotationEnv(dataclasses.replace(cfg.env, num_worlds=8)).sim.variant_ids.tolist()
    shares = [RotationEnv(rank_config(cfg, 2, r).env).sim.variant_ids.tolist() for r in range(2)]
    assert shares[0] + shares[1] == whole and shares[0] != shares[1]
