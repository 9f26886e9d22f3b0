"""The evaluation's tables: every row (``results``), stage 1 beside stage 2 (``results_stages``),
and the statistics over seeds they share with the paper's figures."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

METRIC_LABELS = {"torque": "Torque", "work": "Work ×10", "dof_acc": "DofAcc", "dof_vel": "DofVel",
                 "lin_vel": "LinVel ×10"}  # fmt: skip
PRINT_SCALE = {"work": 10.0, "lin_vel": 10.0}  # the paper prints Work and LinVel ×10


def write_table(rows: list[dict], out_dir: Path, name: str = "results", *,
                missing: Mapping[str, str] | None = None) -> tuple[Path, Path]:  # fmt: skip
    """``<name>.csv`` and ``<name>.md`` (Work and LinVel ×10 in the markdown, as the paper).

    Rows carry ``policy``, ``protocol``, ``state`` (and ``level`` in sweeps) and the figures.
    ``missing``: contenders left out (name → the option that would give them), listed under
    the markdown table.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with open(out_dir / f"{name}.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=cols)
        writer.writeheader()
        writer.writerows(rows)
    keys = ["policy", "protocol", "state"] + [k for k in ("level", "seed") if any(k in r for r in rows)]
    head = [*keys, "success %", "Torque", "Work ×10", "DofAcc", "DofVel", "LinVel ×10"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join([*(str(r.get(k, "")) for k in keys), f"{100 * r['success']:.2f}",
                                        f"{r['torque']:.3f}", f"{10 * r['work']:.3f}", f"{r['dof_acc']:.3f}",
                                        f"{r['dof_vel']:.3f}", f"{10 * r['lin_vel']:.3f}"]) + " |")  # fmt: skip
    if missing:
        lines += ["", "Missing (not evaluated): " + ", ".join(f"{n} (needs {why})" for n, why in missing.items())]
    md = out_dir / f"{name}.md"
    md.write_text("\n".join(lines) + "\n")
    return out_dir / f"{name}.csv", md


def write_stage_table(rows: list[dict], out_dir: Path, name: str = "results_stages") -> Path:
    """``<name>.md``: success % of stage 1 (noisy state) beside stage 2 (estimate) per policy and
    protocol, mean ± sample std over the seeds of the rows."""
    success: dict[tuple, list[float]] = {}
    for r in rows:
        success.setdefault((r["policy"], r["protocol"], r["state"]), []).append(100 * r["success"])
    pairs = dict.fromkeys((r["policy"], r["protocol"]) for r in rows)
    lines = ["| policy | protocol | stage 1 (noisy) success % | stage 2 (estimate) success % |", "|---|---|---|---|"]
    for policy, protocol in pairs:
        cells = [success.get((policy, protocol, s)) for s in ("noisy", "estimate")]
        lines.append(f"| {policy} | {protocol} | " + " | ".join(format_stat(*seed_stats(c)) if c else "—"
                                                             for c in cells) + " |")  # fmt: skip
    path = out_dir / f"{name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def seed_stats(values: Sequence[float]) -> tuple[float, float | None]:
    """(mean, sample standard deviation) over seeds; the deviation is None for a single seed."""
    if not values:
        raise ValueError("seed_stats needs at least one value")
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, None
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def format_stat(mean: float | None, std: float | None, digits: int = 2) -> str:
    """``mean ± std`` (``mean`` alone without a std, ``—`` without a mean)."""
    if mean is None:
        return "—"
    return f"{mean:.{digits}f}" + ("" if std is None else f" ± {std:.{digits}f}")

