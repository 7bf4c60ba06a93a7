"""Figures (matplotlib, the optional ``plot`` extra). Importing this module needs matplotlib;
callers catch ImportError and tell the user how to install it."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")   # files only, no screen
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def allan_figure(results, sensor: str, unit: str, path: Path) -> None:
    """Log-log Allan deviation per axis, like the thesis's figures 4.24–4.26."""
    fig, ax = plt.subplots(figsize=(7, 5))
    for axis, r in zip("xyz", results, strict=True):
        ax.loglog(r.taus_s, r.adev, label=f"{axis}: N = {r.density:.3g} {unit}/√Hz")
    ax.axvline(1.0, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("τ (s)")
    ax.set_ylabel(f"Allan deviation σ(τ) ({unit})")
    ax.set_title(f"Allan deviation, {sensor}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def series_figure(path: Path, title: str, ylabel: str, series: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """One quantity over time, several sources (sensor, filter, truth/reference)."""
    fig, ax = plt.subplots(figsize=(9, 4))
    for label, (t, y) in series.items():
        ax.plot(t, y, label=label, lw=1.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
