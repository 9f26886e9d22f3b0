"""PNG figures of the evaluation: robustness sweeps and training curves over seeds (mean ± std)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path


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


def plot_sweep(plt, rows: list[dict], *, x: str, out: Path, title: str) -> Path:
    """Success vs ``x`` per policy (rows carry ``policy``, ``x`` and ``success``)."""
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    for policy in dict.fromkeys(r["policy"] for r in rows):
        pts = sorted((r[x], 100 * r["success"]) for r in rows if r["policy"] == policy)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=policy)
    ax.set_xlabel(x), ax.set_ylabel("success %"), ax.set_title(title), ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_curves(plt, run_dirs: list[str], *, key: str, out: Path) -> Path:
    """Mean ± std of ``key`` against frames over runs (their ``curve.json``), cut to the shortest."""
    import numpy as np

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
