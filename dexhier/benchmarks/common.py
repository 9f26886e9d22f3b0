"""Shared pieces of the benchmarks: timing, the JSON result convention and where results go."""

from __future__ import annotations

import datetime as _dt
import json
import re
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import torch

from dexhier.training.checkpoint import git_revision

REPO = Path(__file__).resolve().parents[2]
"""The repository this package sits in (a clone installed with ``pip install -e .``)."""
RESULTS = REPO / "benchmarks" / "results"
"""The results folder: one subfolder per benchmark (see :func:`results_dir`)."""


def results_dir(folder: str) -> Path:
    """Where a benchmark writes its JSON by default (``--out``): its folder under ``RESULTS``."""
    return RESULTS / folder


def device_name(device: str) -> str:
    return torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"


def time_per_call(fn: Callable[[], None], *, device: str, warmup: int, iters: int, repeats: int = 3) -> float:
    """Median seconds per ``fn()`` call over ``repeats`` timed blocks of ``iters`` calls."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        if device.startswith("cuda"):
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            torch.cuda.synchronize()
            start.record()
            for _ in range(iters):
                fn()
            end.record()
            torch.cuda.synchronize()
            samples.append(start.elapsed_time(end) / 1000.0 / iters)
        else:
            t0 = time.perf_counter()
            for _ in range(iters):
                fn()
            samples.append((time.perf_counter() - t0) / iters)
    return statistics.median(samples)


def card_slug(device: str) -> str:
    """The device's card name for file names, e.g. ``nvidia-h100-80gb-hbm3`` or ``cpu``."""
    return re.sub(r"[^A-Za-z0-9]+", "-", device_name(device)).strip("-").lower() or "cpu"


def write_result(name: str, device: str, rows: list[dict], out_dir: str | Path, *, tag: str = "") -> Path:
    """Writes ``<out_dir>/<name>-<card>-<date>[-tag].json``: the benchmark, the card, the git
    revision, the date, the float32 matmul precision and the rows."""
    card = device_name(device)
    now = _dt.datetime.now(_dt.timezone.utc)
    suffix = f"-{tag}" if tag else ""
    path = Path(out_dir) / f"{name}-{card_slug(device)}-{now.date().isoformat()}{suffix}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    # the float32 matmul precision of the process as the last stage set it (each row records its own tf32)
    doc = {"benchmark": name, "device": card, "git": git_revision(), "date": now.isoformat(timespec="seconds"),
           "float32_matmul_precision": torch.get_float32_matmul_precision(), "rows": rows}
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def print_table(rows: list[dict]) -> None:
    if not rows:
        return
    keys = list(rows[0])
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys))


def write_profile(prof, path: Path, *, benchmark: str, device: str, rows: int, **fields) -> Path:
    """Writes a ``torch.profiler`` run's top operators (by device and by host time) to ``path``
    with ``fields``, prints the table, and returns ``path``."""
    sort_key = "device_time_total" if device.startswith("cuda") else "cpu_time_total"
    doc = {"benchmark": benchmark, "device": device_name(device), "git": git_revision(), **fields,
           "by_device_time": top_ops(prof, sort_key, rows), "by_host_time": top_ops(prof, "cpu_time_total", rows)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    print(prof.key_averages().table(sort_by=sort_key, row_limit=rows))
    return path


def top_ops(prof, key: str, rows: int) -> list[dict]:
    """The ``rows`` largest operators of a ``torch.profiler`` run by ``key`` (e.g. ``cpu_time_total``)."""
    events = sorted(prof.key_averages(), key=lambda e: getattr(e, key), reverse=True)[:rows]
    return [{"name": e.key, "calls": e.count, "device_us": e.device_time_total, "host_us": e.cpu_time_total,
             "self_host_us": e.self_cpu_time_total} for e in events]
