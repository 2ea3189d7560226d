"""Figures. Each topic has its own module; all use matplotlib's non-interactive Agg
backend, and :func:`save_figure` writes any of them."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402  (after the backend is chosen)


def minus(text: str) -> str:
    """``text`` with its hyphens as typographic minus signs, as matplotlib's axes write them."""
    return text.replace("-", "−")


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` (suffix picks the format), creating the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150, bbox_inches="tight")
    return path
