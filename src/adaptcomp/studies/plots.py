"""Figures drawn with matplotlib: each function returns a Figure; :func:`save` writes PNG and SVG.

The figures are made with matplotlib's object interface (``matplotlib.figure.Figure``), not
pyplot: importing adaptcomp never changes the user's backend, a notebook shows the returned
figure, and nothing is left open in pyplot's registry.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from .._io import replacing

if TYPE_CHECKING:  # a Result draws itself with result_figure: no import cycle
    from ..files.result import Result

STYLES = ["-", "--", "-.", ":"]


def save(fig: Figure, stem: str | Path) -> list[Path]:
    """Write a figure as ``STEM.png`` (120 dpi) and ``STEM.svg``, each atomically; their paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    stem : str or Path
        The path without its suffix.

    Returns
    -------
    list of Path
        The PNG and the SVG.
    """
    import matplotlib

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    # the tight box computed once for both files: bbox_inches="tight" would lay the figure out again for each
    # (a third of the time of `adaptcomp reproduce` with cached kernels)
    box = fig.get_tightbbox().padded(matplotlib.rcParams["savefig.pad_inches"])
    paths = []
    for ext in ("png", "svg"):
        p = stem.with_name(f"{stem.name}.{ext}")  # not with_suffix: a stem such as "noise-0.5q" keeps its dot
        with replacing(p) as tmp:
            fig.savefig(tmp, format=ext, dpi=120 if ext == "png" else None, bbox_inches=box)
        paths.append(p)
    return paths


class _Shown(Figure):
    """A Figure that a notebook shows by itself (it is not in pyplot, so no backend displays it)."""

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=100, bbox_inches="tight")
        return buf.getvalue()


MAX_POINTS = 4000  # per line: beyond, a line keeps the min and the max of each of 2,000 buckets


def thin(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """A long line cut to about ``max_points`` points that draw the same: each bucket's min and max, in order.

    Parameters
    ----------
    t, y : numpy.ndarray
        The samples.
    max_points : int
        The most points to keep.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The kept samples (the first and the last always among them).
    """
    n = t.size
    if n <= max_points:
        return t, y
    buckets = max_points // 2
    b = -(-n // buckets)
    pad = buckets * b - n
    yy = np.concatenate([y, np.full(pad, y[-1])]).reshape(buckets, b)
    base = np.arange(buckets) * b
    with np.errstate(invalid="ignore"):
        lo, hi = (
            np.nanargmin(np.where(np.isnan(yy), np.inf, yy), axis=1),
            np.nanargmax(np.where(np.isnan(yy), -np.inf, yy), axis=1),
        )
    idx = np.unique(np.concatenate([[0, n - 1], np.minimum(base + lo, n - 1), np.minimum(base + hi, n - 1)]))
    return t[idx], y[idx]


def _plot(ax, t, y, *args, semilogy: bool = False, **kw):
    tt, yy = thin(np.asarray(t), np.asarray(y))
    return (ax.semilogy if semilogy else ax.plot)(tt, yy, *args, **kw)


def _subplots(*args, figsize, **kw):
    fig = _Shown(figsize=figsize)
    return fig, fig.subplots(*args, **kw)


def _window(res: Result, span):
    if span is None:
        return np.ones(res.time.size, dtype=bool)
    return (res.time >= span[0] - 1e-12) & (res.time <= span[1] + 1e-12)


def _finish(ax, *, ylabel: str, title: str, span) -> None:
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if span is not None:
        ax.set_xlim(*span)
    ax.grid(alpha=0.3)
    ax.legend()


def error_figure(results: Sequence[Result], i: int, *, title: str = "", ylabel: str | None = None,
                 span=None) -> Figure:  # fmt: skip
    """The tracking error e_i (0-based i) of several runs on one axis."""
    ylabel = ylabel or f"e{i + 1} = x{i + 1} - x{i + 1}d"
    fig, ax = _subplots(figsize=(7, 4))
    for j, res in enumerate(results):
        w = _window(res, span)
        _plot(ax, res.time[w], res.e[w, i], STYLES[j % len(STYLES)], lw=1.4, label=res.label)
    _finish(ax, ylabel=ylabel, title=title, span=span)
    return fig


def parameter_figure(
    res: Result,
    *,
    title: str = "",
    names: Sequence[str] | None = None,
    span=None,
    ylabel: str = "parameter error theta_hat - theta",
) -> Figure:
    """The parameter errors theta_hat_i - theta_i of one run on one axis."""
    fig, ax = _subplots(figsize=(7, 4))
    w = _window(res, span)
    tt = res.theta_tilde
    for i in range(tt.shape[1]):
        name = names[i] if names else f"{res.names_of_theta()[i]} error"
        _plot(ax, res.time[w], tt[w, i], STYLES[i % len(STYLES)], lw=1.4, label=name)
    _finish(ax, ylabel=ylabel, title=title, span=span)
    return fig


def overview(results: Sequence[Result], *, title: str = "") -> Figure:
    """All runs of a scenario: every tracking error, and every parameter error norm."""
    n = results[0].n
    fig, axes = _subplots(n + 1, 1, figsize=(8, 2.6 * (n + 1)), sharex=True)
    for j, res in enumerate(results):
        st = STYLES[j % len(STYLES)]
        for i in range(n):
            _plot(axes[i], res.time, res.e[:, i], st, lw=1.2, label=res.label)
        norm = np.maximum(np.linalg.norm(res.theta_tilde, axis=1), 1e-16)
        _plot(axes[n], res.time, norm, st, semilogy=True, lw=1.2, label=res.label)
    for i in range(n):
        axes[i].set_ylabel(f"e{i + 1} = x{i + 1} - x{i + 1}d")
        axes[i].grid(alpha=0.3)
    axes[n].set_ylabel("|theta_hat - theta|")
    axes[n].grid(alpha=0.3)
    axes[n].set_xlabel("time t [s]")
    axes[0].legend()
    if title:
        axes[0].set_title(title)
    return fig


def sweep_figures(
    table,
    axes: Sequence[str],
    metrics: Sequence[str],
    out: Path | None = None,
    *,
    grid_axes: Sequence[str] = (),
    title: str = "",
) -> list:
    """Each kept metric against each axis (one figure per axis; on a grid axis the median over the
    random samples), and, when exactly two axes are grids, a heat map per law of the first metric's
    median, all on one colour scale. A law that an axis does not concern is left out of its figure.

    With ``out`` the figures are saved there and their paths returned; without, the Figures."""
    files: list = []
    ok = table[table["status"] == "ok"]
    laws = list(dict.fromkeys(table["law"]))
    shown = list(metrics)[:6]
    for ax_name in axes:
        ncol = min(3, len(shown))
        nrow = int(np.ceil(len(shown) / ncol))
        fig, axs = _subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
        for k, metric in enumerate(shown):
            a = axs[k // ncol, k % ncol]
            for law in laws:
                sub = ok[ok["law"] == law]
                y = sub[metric].to_numpy(dtype=float)
                x = sub[ax_name].to_numpy(dtype=float)
                if not np.isfinite(x).any():
                    continue  # another law's setting
                fin = np.isfinite(y)
                if ax_name in grid_axes and len(x):
                    xs = np.unique(x[np.isfinite(x)])
                    median = [np.median(y[(x == v) & fin]) if np.any(fin[x == v]) else np.nan for v in xs]
                    a.plot(xs, median, "o-", lw=1.2, ms=4, label=law)
                else:
                    a.plot(x[fin], y[fin], ".", ms=3, alpha=0.6, label=law)
            a.set_xlabel(ax_name)
            a.set_ylabel(metric)
            a.grid(alpha=0.3)
            if k == 0:
                a.legend(fontsize=7)
        for k in range(len(shown), nrow * ncol):
            axs[k // ncol, k % ncol].axis("off")
        fig.suptitle(f"{title}: metrics against {ax_name}" if title else f"metrics against {ax_name}")
        fig.tight_layout()
        files += _keep(fig, out, f"sweep_{_stem(ax_name)}")
    if len(grid_axes) == 2 and shown:
        gx, gy = grid_axes
        metric = shown[0]
        maps = {}
        for law in laws:
            sub = table[table["law"] == law]
            if sub[gx].isna().all() or sub[gy].isna().all():
                continue  # an axis of another law: no map for this one
            xs, ys = np.unique(sub[gx].to_numpy(float)), np.unique(sub[gy].to_numpy(float))
            Z = np.full((ys.size, xs.size), np.nan)
            for i, yv in enumerate(ys):
                for k, xv in enumerate(xs):
                    cell = sub[(sub[gx] == xv) & (sub[gy] == yv) & (sub["status"] == "ok")][metric].to_numpy(float)
                    cell = cell[np.isfinite(cell)]
                    if cell.size:
                        Z[i, k] = np.median(cell)
            maps[law] = (xs, ys, Z)
        finite = [Z[np.isfinite(Z)] for _, _, Z in maps.values() if np.isfinite(Z).any()]
        lo, hi = (min(v.min() for v in finite), max(v.max() for v in finite)) if finite else (None, None)
        fig, axs = _subplots(1, max(len(maps), 1), figsize=(4.6 * max(len(maps), 1), 3.8), squeeze=False)
        for j, (law, (xs, ys, Z)) in enumerate(maps.items()):
            a = axs[0, j]
            im = a.imshow(Z, origin="lower", aspect="auto", cmap="viridis", vmin=lo, vmax=hi)  # one scale for all
            a.set_xticks(range(xs.size), [f"{v:g}" for v in xs], rotation=45, fontsize=7)
            a.set_yticks(range(ys.size), [f"{v:g}" for v in ys], fontsize=7)
            a.set_xlabel(gx)
            a.set_ylabel(gy)
            a.set_title(f"{law}: median {metric}", fontsize=9)
            fig.colorbar(im, ax=a)
        fig.tight_layout()
        files += _keep(fig, out, f"sweep_heatmap_{_stem(metric)}")
    return files


def compare_figures(results: Sequence[Result], out: Path | None = None, title: str = "") -> list:
    """Every law's position error on one axis, and every law's parameter errors (one axis each).

    With ``out`` the figures are saved there and their paths returned; without, the Figures."""
    files = []
    fig, ax = _subplots(figsize=(8, 4.5))
    for j, r in enumerate(results):
        _plot(ax, r.time, r.e[:, 0], STYLES[j % 4], lw=1.2, label=r.label)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("position error e1 = x1 - x1d")
    ax.set_title(f"{title}: position error of every law")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    files += _keep(fig, out, "compare_position_error")
    r_ = results[0].r
    fig, axes = _subplots(r_, 1, figsize=(8, 3.2 * r_), sharex=True, squeeze=False)
    for i in range(r_):
        a = axes[i, 0]
        for j, r in enumerate(results):
            _plot(a, r.time, r.theta_tilde[:, i], STYLES[j % 4], lw=1.2, label=r.label)
        a.set_ylabel(f"{results[0].names_of_theta()[i]}: theta_hat - theta")
        a.axhline(0, color="0.6", lw=0.6)
        a.grid(alpha=0.3)
    axes[0, 0].set_title(f"{title}: parameter error of every law")
    axes[0, 0].legend(fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("time t [s]")
    files += _keep(fig, out, "compare_parameter_error")
    return files


def _keep(fig: Figure, out: Path | None, stem: str) -> list:
    """Save a figure in ``out`` (its two paths), or, with no folder, hand the figure back."""
    return [fig] if out is None else save(fig, Path(out) / stem)


def result_figure(res: Result) -> Figure:
    """One run: x1 and x1d, every tracking error, the estimates against theta, and u (and V)."""
    n, r = res.n, res.r
    rows = 2 + n + (res.V is not None)
    fig, axes = _subplots(rows, 1, figsize=(8, 2.0 * rows), sharex=True)
    _plot(axes[0], res.time, res.x[:, 0], lw=1.3, label="x1")
    _plot(axes[0], res.time, res.xd[:, 0], "--", lw=1.1, label="x1d")
    axes[0].set_ylabel("position")
    for i in range(n):
        _plot(axes[1 + i], res.time, res.e[:, i], lw=1.2)
        axes[1 + i].set_ylabel(f"e{i + 1}")
    a = axes[1 + n]
    for i in range(r):
        label = res.names_of_theta()[i]
        line = _plot(a, res.time, res.theta_hat[:, i], STYLES[i % len(STYLES)], lw=1.2, label=label)[0]
        a.axhline(res.theta[i], color=line.get_color(), lw=0.7, alpha=0.6)
    a.set_ylabel("estimates (lines: theta)")
    if res.V is not None:
        _plot(axes[-1], res.time, np.maximum(res.V, 1e-300), semilogy=True, lw=1.2)
        axes[-1].set_ylabel("V")
    for a in axes:
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1 + n].legend(fontsize=8, ncol=min(r, 4))
    axes[-1].set_xlabel("time t [s]")
    axes[0].set_title(f"{res.label} ({res.law}): {res.status}")
    return fig


def _stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_")
