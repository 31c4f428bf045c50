"""The in-process layer of the caches on :func:`adaptcomp.simulate`'s path: one dict, by structure.

``docs/design.md`` ("Caches") has the three layers in a table: (1) ``simulate._PREPARED``, a call's
checked and packed parts by the parts' ids and a snapshot of their state; (2) this one; (3) the kernel
cache on disk (:func:`adaptcomp.engine.cache_dir`).

:data:`STRUCTURES` maps a structure key (:func:`adaptcomp.loop.structure_key`: what the assembled loop
depends on, no number in it) to an :class:`Entry`: the loop assembled for it
(:func:`adaptcomp.loop.assemble_with_values`), the generated blocks of its kernels by (method, codegen
options) and its loaded kernels by (method, codegen options, backend), which :mod:`adaptcomp.engine`
fills.  Nothing else in the process keeps a loop, a generated source or a loaded kernel: a number
changed is a new parameter vector for the same entry, a structure changed is another entry, and
:func:`adaptcomp.engine.heal` drops the one kernel it replaces.  The entries live as long as the
process (a process runs a few structures, a sweep one); :func:`clear` empties it.

This module imports nothing of adaptcomp's, so that the loop's assembly and the engine share it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Entry", "Key", "STRUCTURES", "clear"]


class Key(tuple):
    """A structure key whose hash is computed once: a loop's structure is a deep tuple, and the entry of a loop
    is looked up by it on every run (a tuple hashes itself anew each time: some microseconds a call)."""

    def __hash__(self) -> int:
        h = self.__dict__.get("hash")
        if h is None:
            h = self.__dict__["hash"] = tuple.__hash__(self)
        return h

    def __reduce__(self):  # pickled without its hash: another process hashes texts with another seed
        return (Key, (tuple(self),))


@dataclass(eq=False)
class Entry:
    """What the process holds for one structure."""

    loop: Any  # the ClosedLoop assembled for it
    blocks: dict[tuple, dict[str, str]] = field(default_factory=dict)  # (method, options) -> generated blocks
    kernels: dict[tuple, Any] = field(default_factory=dict)  # (method, options, backend) -> engine.Kernel
    lanes: dict[tuple, Any] = field(default_factory=dict)  # (method, options, L) -> lanes.LaneKernel or None


STRUCTURES: dict[tuple, Entry] = {}


def clear() -> None:
    """Forget every loop, generated block and loaded kernel of this process (the disk keeps its kernels)."""
    STRUCTURES.clear()
