"""Loggers for training runs: TorchRL's W&B logger (offline by default) or its CSV logger.

``make_logger(kind="auto")`` uses W&B when ``wandb`` imports and TorchRL's CSV logger
otherwise (with a warning saying so). ``WANDB_MODE`` is set to ``offline`` unless the user set
it, so nothing leaves the machine unless configured (``WANDB_MODE=online``). A run started by
``wandb agent`` (``WANDB_SWEEP_ID`` set) defaults to ``online`` instead: the sweep's server
must receive each run's config and metric, or it re-issues the run and never learns.
"""

from __future__ import annotations

import importlib.util
import os
import uuid
import warnings
from pathlib import Path

from torchrl.record.loggers import Logger
from torchrl.record.loggers.csv import CSVLogger

LOGGER_KINDS = ("auto", "wandb", "csv", "none")


def default_wandb_mode() -> str:
    """Set ``WANDB_MODE`` where the user has not: "online" under a sweep agent, else "offline"."""
    in_sweep = bool(os.environ.get("WANDB_SWEEP_ID"))
    if "WANDB_MODE" not in os.environ:
        os.environ["WANDB_MODE"] = "online" if in_sweep else "offline"
        if in_sweep:
            print("[dexhier] W&B online: this run belongs to sweep " + os.environ["WANDB_SWEEP_ID"])
    elif in_sweep and os.environ["WANDB_MODE"] in ("offline", "dryrun", "disabled"):
        warnings.warn(f"WANDB_MODE={os.environ['WANDB_MODE']} under a W&B sweep agent: the sweep never sees "
                      "this run's metric and will issue its parameters again", stacklevel=2)  # fmt: skip
    return os.environ["WANDB_MODE"]


RUN_ID_FILE = "wandb_run_id"


def persistent_run_id(out_dir: str | Path) -> str:
    """The W&B run id of the run folder ``out_dir``: made once and kept in ``RUN_ID_FILE``, so a
    resumed run logs into the same W&B run instead of a new one."""
    path = Path(out_dir) / RUN_ID_FILE
    if path.exists():
        return path.read_text().strip()
    path.parent.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex[:12]
    path.write_text(run_id + "\n")
    return run_id


def trim_csv_logs(logger: Logger | None, *, after_step: int) -> None:
    """Drops the rows a CSV logger wrote beyond ``after_step`` (those of a killed run after its
    last checkpoint, which the resumed run logs again). W&B needs no trimming: a resumed run
    logs into the same W&B run (see :func:`persistent_run_id`), which keeps one row per step."""
    if not isinstance(logger, CSVLogger):
        return
    for path in Path(logger.experiment.log_dir, "scalars").glob("**/*.csv"):
        lines = path.read_text().splitlines()
        kept = [line for line in lines if int(float(line.split(",", 1)[0])) <= after_step]
        if len(kept) != len(lines):
            path.write_text("".join(f"{line}\n" for line in kept))


def make_logger(kind: str, *, out_dir: str | Path, exp_name: str, project: str = "dexhier",
                config: dict | None = None, group: str | None = None) -> Logger | None:
    """A TorchRL logger writing under ``out_dir``; ``kind`` in :data:`LOGGER_KINDS`.

    Args:
        kind: "wandb", "csv", "auto" (wandb if installed, else csv) or "none".
        out_dir: run folder (W&B files go to ``out_dir/wandb``, CSV to ``out_dir/csv``).
        exp_name: run name. project / group: W&B project and group (e.g. a sweep).
        config: hyper-parameters logged with the run.
    """
    if kind not in LOGGER_KINDS:
        raise ValueError(f"logger={kind!r}; choose one of {LOGGER_KINDS}")
    if kind == "none":
        return None
    has_wandb = importlib.util.find_spec("wandb") is not None
    if kind == "auto":
        if not has_wandb:
            warnings.warn("wandb is not installed: logging to CSV instead (pip install wandb for W&B)",
                          stacklevel=2)
        kind = "wandb" if has_wandb else "csv"
    out_dir = Path(out_dir)
    if kind == "csv":
        logger = CSVLogger(exp_name=exp_name, log_dir=str(out_dir / "csv"))
    else:
        if not has_wandb:
            raise ImportError("logger=wandb but wandb is not installed; pip install wandb or use logger=csv")
        from torchrl.record.loggers.wandb import WandbLogger

        offline = default_wandb_mode() in ("offline", "dryrun")
        (out_dir / "wandb").mkdir(parents=True, exist_ok=True)
        # a sweep agent assigns its runs' ids itself
        run_id = None if os.environ.get("WANDB_SWEEP_ID") else persistent_run_id(out_dir)
        logger = WandbLogger(exp_name=exp_name, offline=offline, save_dir=str(out_dir), project=project,
                             group=group, config=config or {}, id=run_id)
    if config and kind == "csv":
        logger.log_hparams(config)
    return logger
