"""Figures drawn with matplotlib (off-screen), each saved as PNG and SVG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .result import Result  # noqa: E402

STYLES = ["-", "--", "-.", ":"]


def _save(fig, stem: Path) -> list[Path]:
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        p = stem.with_suffix(f".{ext}")
        fig.savefig(p, dpi=120 if ext == "png" else None, bbox_inches="tight")
        paths.append(p)
    plt.close(fig)
    return paths


def _window(res: Result, span):
    if span is None:
        return np.ones(res.time.size, dtype=bool)
    return (res.time >= span[0] - 1e-12) & (res.time <= span[1] + 1e-12)


def error_figure(results: Sequence[Result], i: int, stem: Path, *, title: str, ylabel: str,
                 span=None) -> list[Path]:
    """The tracking error e_i of several runs on one axis."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, res in enumerate(results):
        w = _window(res, span)
        ax.plot(res.time[w], res.e[w, i], STYLES[j % len(STYLES)], lw=1.4, label=res.label)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if span is not None:
        ax.set_xlim(*span)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, stem)


def parameter_figure(res: Result, stem: Path, *, title: str, names: Sequence[str] | None = None,
                     span=None, ylabel: str = "parameter error theta_hat - theta (units in the legend)") -> list[Path]:
    """The parameter errors theta_hat_i - theta_i of one run on one axis."""
    fig, ax = plt.subplots(figsize=(7, 4))
    w = _window(res, span)
    tt = res.theta_tilde
    for i in range(tt.shape[1]):
        name = names[i] if names else f"theta_tilde{i + 1}"
        ax.plot(res.time[w], tt[w, i], STYLES[i % len(STYLES)], lw=1.4, label=name)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if span is not None:
        ax.set_xlim(*span)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, stem)


def overview(results: Sequence[Result], stem: Path, *, title: str = "") -> list[Path]:
    """All runs of a scenario: every tracking error, and every parameter error norm."""
    n = results[0].n
    fig, axes = plt.subplots(n + 1, 1, figsize=(8, 2.6 * (n + 1)), sharex=True)
    for j, res in enumerate(results):
        st = STYLES[j % len(STYLES)]
        for i in range(n):
            axes[i].plot(res.time, res.e[:, i], st, lw=1.2, label=res.label)
        axes[n].semilogy(res.time, np.maximum(np.linalg.norm(res.theta_tilde, axis=1), 1e-16), st, lw=1.2,
                         label=res.label)
    for i in range(n):
        axes[i].set_ylabel(f"e{i + 1} = x{i + 1} - x{i + 1}d")
        axes[i].grid(alpha=0.3)
    axes[n].set_ylabel("|theta_hat - theta|")
    axes[n].grid(alpha=0.3)
    axes[n].set_xlabel("time t [s]")
    axes[0].legend()
    if title:
        axes[0].set_title(title)
    return _save(fig, stem)
