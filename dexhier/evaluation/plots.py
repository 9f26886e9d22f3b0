"""PNG figures of the evaluation: the robustness sweeps and training curves over seeds (mean ± std).

Fig. 3 is drawn by :mod:`dexhier.evaluation.fig3`, Fig. 6 by :mod:`dexhier.evaluation.fig6`, the
rollout video by :mod:`dexhier.evaluation.video`.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np


def pyplot(mode: str):
    """matplotlib's pyplot (Agg) or None; ``mode`` "true" raises when missing, "auto" warns."""
    if mode == "false":
        return None
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        if mode == "true":
            raise ImportError("plots=true needs matplotlib: pip install matplotlib (or plots=false)") from None
        warnings.warn("matplotlib is not installed: no PNG plots (pip install matplotlib)", stacklevel=2)
        return None
    return plt


def _contender_label(row: dict) -> str:
    return f"{row['policy']} ({row['state']})"


def plot_sweep(plt, rows: list[dict], *, out: Path, xlabel: str, title: str) -> Path:
    """Success % per level, one series per contender (``policy (state)``).

    Rows carry ``policy``, ``state``, ``level`` (label), ``x`` (number, or None for a
    categorical sweep) and ``success``. Numeric sweeps draw lines over ``x``; categorical ones
    draw grouped bars in the order the levels first appear.
    """
    labels = list(dict.fromkeys(_contender_label(r) for r in rows))
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    if all(r["x"] is not None for r in rows):
        for label in labels:
            pts = sorted((r["x"], 100 * r["success"]) for r in rows if _contender_label(r) == label)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label)
    else:
        levels = list(dict.fromkeys(r["level"] for r in rows))
        width = 0.8 / len(labels)
        for i, label in enumerate(labels):
            success = {r["level"]: 100 * r["success"] for r in rows if _contender_label(r) == label}
            xs = [j + (i - (len(labels) - 1) / 2) * width for j in range(len(levels))]
            bars = ax.bar(xs, [success.get(level, float("nan")) for level in levels], width=width, label=label)
            ax.bar_label(bars, fmt="%.0f", fontsize=6)
        ax.set_xticks(range(len(levels)), levels, rotation=20)
    ax.set_xlabel(xlabel), ax.set_ylabel("success %"), ax.set_ylim(0, 100), ax.set_title(title)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_curves(plt, run_dirs: list[str], *, key: str, out: Path) -> Path:
    """Mean ± std of ``key`` against frames over runs (their ``curve.json``), cut to the shortest."""
    curves = [json.loads((Path(d) / "curve.json").read_text()) for d in run_dirs]
    n = min(len(c) for c in curves)
    frames = np.array([row["frames"] for row in curves[0][:n]])
    values = np.array([[row.get(key) if row.get(key) is not None else np.nan for row in c[:n]] for c in curves])
    mean, std = np.nanmean(values, 0), np.nanstd(values, 0)
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    ax.plot(frames, mean)
    ax.fill_between(frames, mean - std, mean + std, alpha=0.3)
    ax.set_xlabel("frames"), ax.set_ylabel(key), ax.set_title(f"{key} over {len(curves)} runs")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out

