"""Training curves (episode return and length against env steps) from a run's metrics.csv, and its
periodic deterministic evaluations from eval.csv."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def episode_rows(metrics_csv: Path) -> dict[str, np.ndarray]:
    """step, return and length of every finished episode in a run's metrics.csv."""
    with open(metrics_csv, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["return"] != ""]
    return {k: np.array([float(r[k]) for r in rows]) for k in ("step", "return", "length")}


def eval_rows(run: Path) -> dict[str, np.ndarray]:
    """step, wall_s and length of a run's periodic deterministic evaluations (RUN/eval.csv); empty
    arrays when it has none."""
    path = Path(run) / "eval.csv"
    rows = np.genfromtxt(path, delimiter=",", names=True, ndmin=1) if path.is_file() else np.zeros(0)
    return {k: rows[k].astype(float) if rows.size else np.zeros(0) for k in ("step", "wall_s", "length")}


def plot_curves(metrics_csv: Path, out: Path, window: int = 20) -> Path:
    """Plot return and episode length (raw, and a running mean over ``window`` episodes) to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = episode_rows(metrics_csv)
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for ax, key, label in zip(axes, ("return", "length"), ("episode return", "episode length")):
        ax.plot(ep["step"], ep[key], alpha=0.3, lw=0.8)
        if len(ep[key]) >= window:
            smooth = np.convolve(ep[key], np.ones(window) / window, mode="valid")
            ax.plot(ep["step"][window - 1:], smooth, lw=1.5, label=f"mean of {window}")
            ax.legend(loc="lower right")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    evals = eval_rows(Path(metrics_csv).parent)
    if len(evals["step"]):  # the trainer's periodic deterministic evaluation, when it ran one
        axes[1].plot(evals["step"], evals["length"], "k.-", lw=1, label="deterministic eval")
        axes[1].legend(loc="upper left")
    axes[-1].set_xlabel("env steps")
    axes[0].set_title(Path(metrics_csv).parent.name)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return Path(out)
