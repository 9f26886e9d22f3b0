"""A stage's run under torchrun, as its script runs it, that records what the tests compare.

    python -m torch.distributed.run --nproc-per-node 2 tests/training/distributed_run.py \\
        RECORD train_skill_teacher out_dir=... [overrides]

Every rank writes under ``RECORD/rank<r>/``: ``initial.pt`` (the learner's and the modules'
state before the first update, after the ranks' start), ``batch_<i>.pt`` (the batch of update
``i`` as the collector gave it), ``state_<i>.pt`` (the state after it) and ``writes.txt`` (one
line per checkpoint or curve the rank wrote).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from dexhier import distributed
from dexhier.stages import STAGES, run_stage
from dexhier.stages.runner import Stage
from dexhier.training import trainer

CONFIGS = Path(__file__).resolve().parents[2] / "experiments" / "configs"


def learner_state(learner, modules) -> dict:
    return {
        "learner": learner.state_dict(),
        "modules": {k: m.state_dict() for k, m in modules.items()},
    }


class RecordingLearner:
    """Delegates to ``learner``; saves each batch it gets and the state around each update."""

    def __init__(self, learner, modules, folder: Path) -> None:
        self.learner, self.modules, self.folder, self.updates = learner, modules, folder, 0

    def update(self, batch):
        if self.updates == 0:
            torch.save(learner_state(self.learner, self.modules), self.folder / "initial.pt")
        # plain tensors, so that the tests load every file with weights_only=True
        torch.save({"batch_size": list(batch.batch_size), "data": batch.to_dict()},
                   self.folder / f"batch_{self.updates}.pt")  # fmt: skip
        metrics = self.learner.update(batch)
        torch.save(
            learner_state(self.learner, self.modules), self.folder / f"state_{self.updates}.pt"
        )
        self.updates += 1
        return metrics

    def state_dict(self) -> dict:
        return self.learner.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_state_dict(state)


def noting(fn, folder: Path, what: str):
    """``fn``, which first adds a line to ``folder/writes.txt``."""

    def wrapped(*args, **kwargs):
        with open(folder / "writes.txt", "a") as log:
            log.write(f"{what}\n")
        return fn(*args, **kwargs)

    return wrapped


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("record")
    p.add_argument("stage", choices=sorted(STAGES))
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()
    folder = Path(args.record) / f"rank{os.environ.get('RANK', '0')}"
    folder.mkdir(parents=True, exist_ok=True)
    trainer.save_checkpoint = noting(trainer.save_checkpoint, folder, "checkpoint")
    trainer.write_curve = noting(trainer.write_curve, folder, "curve")
    real = STAGES[args.stage]

    def build(cfg, device):
        parts = real.build(cfg, device)
        parts.learner = RecordingLearner(parts.learner, parts.modules, folder)
        return parts

    with initialize_config_dir(config_dir=str(CONFIGS / args.stage), version_base="1.3"):
        cfg = compose("config", overrides=args.overrides)
    run_stage(cfg, Stage(real.name, real.config, build))
    assert not distributed.initialised()  # run_stage left the process group


if __name__ == "__main__":
    main()
