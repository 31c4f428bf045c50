"""Sweep specification files: a base scenario, the axes and the settings of a sweep, in TOML."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..files.scenario import ScenarioError, load, packaged, parse_toml, read_text
from .axes import SweepError
from .plan import make_plan

__all__ = ["SPEC_KEYS", "load_spec"]

SPEC_KEYS = {"base", "laws", "runs", "seed", "metrics", "chunk_size", "trace_every", "axes", "figures", "sampling"}


def load_spec(path: str | Path, chunk_size: int | None = None) -> dict:
    """Read and check a sweep specification file; the base path is relative to it.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    chunk_size : int, optional
        Runs per chunk, instead of the file's ``chunk_size``.

    Returns
    -------
    dict
        ``file``, ``base`` (the scenario's path), ``data`` (the file's tables) and ``plan``.
    """
    path = Path(path)
    file = str(path)
    data = parse_toml(read_text(path, SweepError), file, SweepError)
    for k in data:
        if k not in SPEC_KEYS:
            raise SweepError(file, k, f"unknown key; the keys of a sweep file are: {', '.join(sorted(SPEC_KEYS))}")
    if "base" not in data or not isinstance(data["base"], str):
        raise SweepError(file, "base", "missing; give the scenario file to vary (relative to this file) or the name "
                         "of a shipped one")  # fmt: skip
    if "figures" in data and not isinstance(data["figures"], bool):
        raise SweepError(file, "figures", f"must be true or false, got {data['figures']!r:.60}")
    if not isinstance(data.get("axes"), dict):
        raise SweepError(file, "axes", "missing; give a table [axes] of paths to vary")
    base = path.parent / data["base"]
    if not base.exists():
        try:
            base = packaged(data["base"].removesuffix(".toml"))
        except InputError:
            raise SweepError(file, "base", f"{data['base']!r} is neither a file (relative to {path.parent}) nor a "
                             "shipped scenario") from None  # fmt: skip
    try:
        sc = load(base)
    except ScenarioError as exc:
        raise SweepError(file, "base", str(exc)) from None
    if chunk_size is not None:  # the command's --chunk-size, over the file's
        data["chunk_size"] = chunk_size
    plan = make_plan(sc, base.read_text(), data["axes"], laws=data.get("laws"), runs=data.get("runs"),
                     seed=data.get("seed", 0), metrics=data.get("metrics"), chunk_size=data.get("chunk_size"),
                     trace_every=data.get("trace_every", 0), sampling=data.get("sampling", "random"),
                     file=file)  # fmt: skip
    return {"file": file, "base": base, "data": data, "plan": plan}
