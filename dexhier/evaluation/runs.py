"""Training run folders as the evaluation reads them: by path, glob or record name, with the
config each recorded; checkpoint options that take one checkpoint or a list (one per seed)."""

from __future__ import annotations

import glob
from collections.abc import Sequence
from pathlib import Path

from dexhier.config import plain
from dexhier.training.checkpoint import RECORDS, record_dir


def checkpoint_list(value, *, option: str) -> list[str]:
    """The checkpoints of an option that takes one checkpoint or a list of them (one per seed):
    null → [], a string → [it]. Each is a path, a run folder or a checkpoint-of-record name."""
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    values = list(plain(value))
    if any(not isinstance(v, str) or not v for v in values):
        raise ValueError(f"{option} must be a checkpoint (path, run folder or record name) or a list of them, "
                         f"got {values}")
    return values


GLOB_CHARS = frozenset("*?[")


def expand_runs(patterns: Sequence[str], *, needs: str) -> tuple[list[Path], list[str]]:
    """Run folders named by ``patterns`` (folders, glob patterns or the names of checkpoints of
    record, ``"planner"``, ``"baseline"``, …; in order, each once) that hold the file ``needs``,
    and what is missing: a pattern that matches no folder, a folder that does not exist or lacks
    ``needs``."""
    found, missing = [], []
    for pattern in patterns:
        if GLOB_CHARS & set(pattern):
            dirs = sorted(Path(p) for p in glob.glob(pattern) if Path(p).is_dir())
            if not dirs:
                missing.append(f"{pattern} (matches no folder)")
        elif not Path(pattern).exists() and pattern in RECORDS:
            dirs = [record_dir(pattern)]
        else:
            dirs = [Path(pattern)]
        for d in dirs:
            if not (d / needs).exists():
                missing.append(f"{d} (no {needs})")
            elif d not in found:
                found.append(d)
    return found, missing


def run_config(run_dir: Path) -> dict:
    """The resolved configuration a training run recorded (its ``config.yaml``)."""
    from omegaconf import OmegaConf

    path = Path(run_dir) / "config.yaml"
    if not path.exists():
        raise FileNotFoundError(f"{run_dir} holds no config.yaml: is it a training run folder (out_dir of a stage)?")
    return OmegaConf.to_container(OmegaConf.load(path), resolve=True)
