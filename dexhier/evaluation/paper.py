"""The paper's figures, stated once, and Table I: ours beside them, over seeds."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

from dexhier.evaluation.episodes import METRICS
from dexhier.evaluation.tables import METRIC_LABELS, PRINT_SCALE, format_stat, seed_stats

# The paper's simulation figures, stated once. Success in % (stage 1: noisy state, σ_r = 0.05 rad,
# σ_p = 0.005 m; stage 2: the policy's own estimator), as (mean, std over seeds) where the paper
# gives a std; the smoothness of Table I as printed (lower is better, Work and LinVel ×10); the
# ablation of Fig. 6 left (stage 1, stage 2); Fig. 3's convergence speed-up of the hierarchy.
# They are set beside the SO(3) protocol's rows.
PAPER = {
    "success": {("hierarchy", "noisy"): (88.25, 1.28), ("hierarchy", "estimate"): (75.24, 1.27),
                ("baseline", "noisy"): (87.34, None), ("baseline", "estimate"): (52.32, None)},
    "smoothness": {"hierarchy": {"torque": 0.15, "work": 0.22, "dof_acc": 0.44, "dof_vel": 0.59, "lin_vel": 0.37},
                   "baseline": {"torque": 0.43, "work": 0.78, "dof_acc": 0.55, "dof_vel": 0.79, "lin_vel": 0.47}},
    "ablation": {"no residual, no feedback": (76.37, 58.12), "residual": (83.63, 68.84),
                 "residual + feedback": (88.25, 75.24)},
    "speedup": 8.0,
    "protocol": "so3",
}  # fmt: skip


# Table I's figures: (label, the evaluation row's state, its column).
TABLE_FIGURES = (("success stage 1 %", "noisy", "success"), ("success stage 2 %", "estimate", "success"),
                 *((f"{METRIC_LABELS[m]} (stage 1)", "noisy", m) for m in METRICS))  # fmt: skip
TABLE_POLICIES = ("hierarchy", "baseline")


def _paper_value(protocol: str, policy: str, state: str, column: str) -> tuple[float | None, float | None]:
    if protocol != PAPER["protocol"]:
        return None, None
    if column == "success":
        return PAPER["success"].get((policy, state), (None, None))
    return PAPER["smoothness"].get(policy, {}).get(column), None


def paper_table(rows: Sequence[Mapping]) -> list[dict]:
    """Table I in long form from the per-seed evaluation rows (``policy``, ``protocol``,
    ``state``, ``seed`` and the figures): one row per (protocol, policy, figure) with the mean
    and sample std over the seeds that have it, their count, and the paper's value (SO(3) only).
    Success is in %, Work and LinVel ×10, as the paper prints them."""
    out = []
    for protocol in dict.fromkeys(r["protocol"] for r in rows):
        for policy in TABLE_POLICIES:
            for label, state, column in TABLE_FIGURES:
                scale = 100.0 if column == "success" else PRINT_SCALE.get(column, 1.0)
                values = [scale * r[column] for r in rows
                          if (r["protocol"], r["policy"], r["state"]) == (protocol, policy, state)]  # fmt: skip
                mean, std = seed_stats(values) if values else (None, None)
                paper, paper_std = _paper_value(protocol, policy, state, column)
                out.append({"protocol": protocol, "policy": policy, "figure": label, "mean": mean, "std": std,
                            "seeds": len(values), "paper": paper, "paper_std": paper_std})  # fmt: skip
    return out


PROTOCOL_TITLES = {"so3": "SO(3) goals", "single": "Single (one axis, π/2 or π)", "multi": "Multi (two axes, π/2 each)"}


def write_paper_table(rows: Sequence[Mapping], out_dir: Path, *, missing: Mapping[str, str] | None = None,
                      name: str = "table1") -> tuple[Path, Path]:  # fmt: skip
    """``<name>.csv`` (:func:`paper_table`) and ``<name>.md``: per protocol, ours beside the
    paper for the hierarchy and the baseline, with the number of seeds behind each column."""
    table = paper_table(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / f"{name}.csv"
    with open(csv_path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(table[0]) if table else ["protocol"])
        writer.writeheader()
        writer.writerows(table)
    lines = ["# Table I: success (stage 1 → stage 2) and smoothness, ours beside the paper",
             "", "Mean ± sample std over the seeds (checkpoints) given; smoothness from the stage-1 runs, lower "
             "is better. The paper's figures are set beside the SO(3) protocol."]  # fmt: skip
    for protocol in dict.fromkeys(r["protocol"] for r in table):
        cells = {(r["policy"], r["figure"]): r for r in table if r["protocol"] == protocol}
        seeds = {p: max(cells[(p, label)]["seeds"] for label, _, _ in TABLE_FIGURES) for p in TABLE_POLICIES}
        lines += ["", f"## {PROTOCOL_TITLES.get(protocol, protocol)}: "
                  + ", ".join(f"{p} {seeds[p]} seed{'s' if seeds[p] != 1 else ''}" for p in TABLE_POLICIES), "",
                  "| figure | " + " | ".join(f"{p} | {p} (paper)" for p in TABLE_POLICIES) + " |",
                  "|---|" + "---|---|" * len(TABLE_POLICIES)]  # fmt: skip
        for label, _, _ in TABLE_FIGURES:
            row = [label]
            for policy in TABLE_POLICIES:
                c = cells[(policy, label)]
                row += [format_stat(c["mean"], c["std"]), format_stat(c["paper"], c["paper_std"])]
            lines.append("| " + " | ".join(row) + " |")
    if missing:
        lines += ["", "Missing (not evaluated): " + ", ".join(f"{n} (needs {why})" for n, why in missing.items())]
    md_path = out_dir / f"{name}.md"
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path

