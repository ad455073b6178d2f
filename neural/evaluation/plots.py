"""Run figures like the paper's: loss curves, ADE/FDE per epoch, ground truth vs generated.

matplotlib is imported inside the functions (Agg backend, files only).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ltlkit._io import atomic_path

__all__ = ["plot_ade_fde", "plot_losses", "plot_trajectories"]


def _figure(ncols: int = 1, size: tuple[float, float] = (5.0, 3.6)) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.subplots(1, ncols, figsize=(size[0] * ncols, size[1]), squeeze=False)


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path


def plot_losses(rows: Sequence[dict[str, Any]], path: Path, title: str = "") -> Path:
    """Training loss terms and validation loss per epoch (log scale)."""
    fig, ax = _figure()
    ax = ax[0, 0]
    epochs = [r["epoch"] for r in rows]
    keys = [k for k in rows[0] if (k.startswith("train_") or k == "val_loss")]
    for key in keys:
        values = np.array([float(r.get(key, np.nan)) for r in rows])
        if np.all(values > 0):
            ax.plot(epochs, values, label=key, lw=2 if key in ("train_loss", "val_loss") else 1)
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_title(title or "losses")
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_ade_fde(rows: Sequence[dict[str, Any]], path: Path, title: str = "") -> Path:
    """Validation ADE and FDE (normalized coordinates) per epoch."""
    fig, ax = _figure()
    ax = ax[0, 0]
    epochs = [r["epoch"] for r in rows]
    for key in ("val_ade", "val_fde"):
        ax.plot(epochs, [float(r[key]) for r in rows], marker="o", ms=3, label=key[4:].upper())
    ax.set_xlabel("epoch")
    ax.set_ylabel("error (normalized coordinates)")
    ax.set_title(title or "ADE / FDE on the validation split")
    ax.legend()
    return _save(fig, path)


def plot_trajectories(workspace: Any, gt: np.ndarray, generated: np.ndarray, path: Path,
                      titles: Sequence[str] = ()) -> Path:
    """Ground truth (B, T, 2) vs generated (B, T, 2) or (K, B, T, 2), one panel each."""
    gen = generated if generated.ndim == 4 else generated[None]  # (K, B, T, 2)
    b = gt.shape[0]
    ncols = min(b, 3)
    nrows = -(-b // ncols)
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 4.2 * nrows), squeeze=False)
    for i in range(nrows * ncols):
        ax = axes[i // ncols, i % ncols]
        if i >= b:
            ax.axis("off")
            continue
        workspace.plot(ax, labels=False, title=titles[i] if i < len(titles) else None)
        ax.plot(gt[i, :, 0], gt[i, :, 1], color="black", lw=2, label="ground truth")
        for k in range(gen.shape[0]):
            ax.plot(gen[k, i, :, 0], gen[k, i, :, 1], color="tab:red", lw=1, alpha=0.7,
                    label="generated" if k == 0 else None)
        if i == 0:
            ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)
