"""Atomic checkpoints: write to a temporary file in the same folder, then ``os.replace``.

A checkpoint is a ``torch.save`` dict with at least ``iteration``, ``frames``, ``config``
(the resolved run configuration), ``git`` (revision of the working tree, ``-dirty`` when it
has uncommitted changes) and whatever state the caller adds (networks, optimizer, curve).
``latest.pt`` always names the newest complete checkpoint; a run killed while writing leaves
the previous one intact.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

LATEST = "latest.pt"


def _read_umask() -> int:
    # os.umask can only be read by setting it: do it once, at import, before any thread (a
    # logger's) could create a file in the moment the mask is 0
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def git_revision(cwd: str | Path | None = None) -> str:
    """Short revision of the repository at ``cwd`` (default: this package's), or "unknown".

    ``DEXHIER_GIT_REV`` overrides it, for copies of the tree that travel without ``.git``.
    """
    if os.environ.get("DEXHIER_GIT_REV"):
        return os.environ["DEXHIER_GIT_REV"]
    where = str(cwd or Path(__file__).resolve().parent)
    try:
        rev = subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], cwd=where, text=True,
                                      stderr=subprocess.DEVNULL).strip()
        dirty = subprocess.run(["git", "diff", "--quiet", "HEAD"], cwd=where, stderr=subprocess.DEVNULL).returncode
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + ("-dirty" if dirty else "")


def save_atomic(obj: Any, path: str | Path) -> Path:
    """``torch.save(obj)`` to ``path`` atomically (temporary file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            torch.save(obj, handle)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp makes the file private (0600); give it the mode an ordinary file gets here
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)  # the rename itself survives a power loss
    return path


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Deletes the temporary files a write killed mid-way left in ``folder`` (see
    :func:`save_atomic`); returns them. Call it only where no other process is writing."""
    stale = sorted(Path(folder).glob(".*.pt.*.tmp"))
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform without directory handles (Windows): the rename is all there is
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_checkpoint(state: dict, out_dir: str | Path, *, iteration: int, keep_every: bool = True) -> Path:
    """Write ``ckpt_<iteration>.pt`` (if ``keep_every``) and ``latest.pt`` atomically."""
    out_dir = Path(out_dir)
    if keep_every:
        save_atomic(state, out_dir / f"ckpt_{iteration:06d}.pt")
    return save_atomic(state, out_dir / LATEST)


# The checkpoints of record: name -> folder under the records root (see ``records_root``).
RECORDS = {"teacher": "skill_teacher", "student": "skill_student", "planner": "planner",
           "estimator": "estimator", "baseline": "baseline", "baseline_estimator": "baseline_estimator"}  # fmt: skip


def records_root() -> Path:
    """Where the checkpoints of record live: ``$DEXHIER_CHECKPOINTS``, else the repository's
    ``checkpoints/`` folder (beside the package in a clone installed with ``pip install -e .``)."""
    if os.environ.get("DEXHIER_CHECKPOINTS"):
        return Path(os.environ["DEXHIER_CHECKPOINTS"])
    return Path(__file__).resolve().parents[2] / "checkpoints"


def record_dir(name: str) -> Path:
    """The folder of the checkpoint of record ``name`` (a key or a folder name of ``RECORDS``)."""
    folder = RECORDS.get(name, name)
    if folder not in RECORDS.values():
        raise ValueError(f"no checkpoint of record named {name!r}; choose one of {sorted(RECORDS)}")
    return records_root() / folder


def checkpoint_file(path: str | Path) -> Path:
    """The checkpoint file ``path`` names: a file, a run folder (its ``latest.pt``), or the name
    of a checkpoint of record (``"teacher"``, ``"student"``, … see ``RECORDS``) unless a file or
    folder of that name exists."""
    if not Path(path).exists() and str(path) in RECORDS:
        record = record_dir(str(path)) / LATEST
        if not record.exists():
            raise FileNotFoundError(
                f"the checkpoint of record {str(path)!r} is not at {record}: it ships with the repository's "
                "checkpoints/ folder (clone it and install with pip install -e ., or set DEXHIER_CHECKPOINTS), "
                "or it has not been trained yet; pass the path of a checkpoint instead")
        return record
    path = Path(path)
    return path / LATEST if path.is_dir() else path


def resolve_resume(resume: str | None, out_dir: str | Path) -> Path | None:
    """Map the ``resume=`` option to a checkpoint path.

    ``None``/"" → no resume (a fresh run; refused when ``out_dir`` already holds a
    checkpoint, which it would overwrite); ``"auto"`` → ``out_dir/latest.pt`` if it exists (else a fresh
    run); ``"latest"`` → ``out_dir/latest.pt`` (must exist); anything else → that path (a
    folder means its ``latest.pt``).
    """
    if not resume:
        if (Path(out_dir) / LATEST).exists():
            raise FileExistsError(
                f"out_dir={str(out_dir)!r} already holds a run ({LATEST}); a fresh run would overwrite it. "
                "Use resume=auto to continue it, or out_dir=<new folder> (or seed=<other>) for a new run."
            )
        return None
    if resume in ("auto", "latest"):
        path = Path(out_dir) / LATEST
        if not path.exists():
            if resume == "latest":
                raise FileNotFoundError(f"resume=latest but {path} does not exist; run without resume first")
            return None
        return path
    path = checkpoint_file(resume)
    if not path.exists():
        raise FileNotFoundError(f"resume={resume!r}: no checkpoint at {path}")
    return path


def load_checkpoint(path: str | Path, *, map_location: str | torch.device = "cpu", extra: Sequence[str] = (),
                    modules: Sequence[str] = (), producer: str | None = None) -> dict:
    """Load a checkpoint written by :func:`save_checkpoint`, without executing code from it.

    The file is read with ``torch.load(weights_only=True)``: tensors, plain containers and
    numbers only. A file that needs any other type (a pickled object, possibly code) is
    refused with a ``ValueError``.

    Args:
        path: the checkpoint, or a run folder (its ``latest.pt``).
        map_location: where its tensors go.
        extra / modules: entries of ``state["extra"]`` / ``state["modules"]`` the caller
            needs; a checkpoint without one raises a ``ValueError`` naming ``producer``, the
            script whose checkpoints hold them (e.g. "train_planner").
    """
    path = checkpoint_file(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}" + (f"; pass a {producer} checkpoint" if producer else ""))
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as err:
        raise ValueError(f"{path} holds more than tensors, containers and numbers, so it is not loaded (it could "
                         f"run code). Only load checkpoints written by DexHier's save_checkpoint. "
                         f"{str(err).splitlines()[0]}") from err
    for key in ("iteration", "config", "git"):
        if key not in state:
            raise KeyError(f"{path} is not a DexHier checkpoint (missing {key!r})")
    missing = [f"extra[{k!r}]" for k in extra if k not in state.get("extra", {})]
    missing += [f"modules[{k!r}]" for k in modules if k not in state.get("modules", {})]
    if missing:
        stage = state["config"].get("stage", "an unknown stage") if isinstance(state["config"], dict) else "?"
        raise ValueError(f"{path} is a {stage} checkpoint and holds no {', '.join(missing)}"
                         + (f"; pass a {producer} checkpoint" if producer else ""))  # fmt: skip
    return state


ABSENT = "<absent>"  # a key one of two compared configs does not have


def config_differences(old: dict, new: dict, prefix: str = "", *, added: bool = True) -> list[str]:
    """``"key: old -> new"`` for every leaf of two nested config dicts that differs.

    ``added=False`` leaves out the keys only ``new`` has (options newer than ``old``)."""
    out = []
    for key in sorted(set(old) | set(new), key=str):
        a, b, name = old.get(key, ABSENT), new.get(key, ABSENT), f"{prefix}{key}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += config_differences(a, b, f"{name}.", added=added)
        elif a != b and (added or key in old):
            out.append(f"{name}: {a!r} -> {b!r}")
    return out
