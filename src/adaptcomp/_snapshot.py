"""A deep picture of the state of adaptcomp's own objects, to tell cheaply whether it has changed.

:func:`adaptcomp.simulate` validates its parts, assembles their loop and packs their numbers on every
call: about half of what a call costs beyond the kernel.  A repeated call with the same parts in the
same state can reuse all of that, and the state is what :func:`snapshot` pictures: every attribute of
every object, deep, arrays by their bytes.  ``snapshot(*objs).holds(*objs)`` is True while nothing of it
has changed, so what was validated and derived from those objects still holds.

Only what can be vouched for is pictured: numbers, texts, numeric arrays, lists, tuples, dicts and
sets of them, sympy expressions (immutable) and objects of adaptcomp's own classes (whose behaviour
is a function of their attributes).  Anything else -- a user's law class, a user's subclass of a
part, a callable, an object array -- makes the snapshot None, and the caller takes its full path.

The picture keeps the immutable values themselves, so that checking it is mostly identity tests (a
few microseconds for simulate's four parts); arrays are compared by their bytes, dtype and shape.
"""

from __future__ import annotations

import sys

import numpy as np

__all__ = ["Snapshot", "snapshot"]

_ATOMS = frozenset({type(None), bool, int, float, complex, str, bytes, np.float64, np.float32, np.int64, np.int32,
                    np.bool_})  # fmt: skip
_DEPTH = 12  # deeper than any part's attributes go: a cycle, or something that is not a part
_OBJ, _SEQ, _MAP, _ARR = range(4)


class _Opaque(Exception):
    """A value whose state cannot be vouched for."""


class Snapshot:
    """The state of some objects when it was taken; :meth:`holds` tells whether they are still in it."""

    __slots__ = ("_root",)

    def __init__(self, nodes: list):
        self._root = (_SEQ, tuple, len(nodes), [(i, *n) for i, n in enumerate(nodes)])  # the objects as one tuple

    def holds(self, *objs) -> bool:
        """Whether ``objs`` (the objects it was taken of, in that order) are in the same state."""
        return _same(self._root, objs)


def snapshot(*objs) -> Snapshot | None:
    """A :class:`Snapshot` of ``objs``, or None if any part of their state is not pictured (see the module's
    text)."""
    sympy = sys.modules.get("sympy")
    basic = sympy.Basic if sympy is not None else ()
    try:
        return Snapshot([_node(o, basic, 0) for o in objs])
    except _Opaque:
        return None


def _node(v, basic, depth: int) -> tuple:
    """(the value itself, True) for an immutable value; (a description of it, False) otherwise."""
    t = type(v)
    if t in _ATOMS or isinstance(v, basic) or (t is tuple and all(_immutable(x, basic) for x in v)):
        return (v, True)
    if depth > _DEPTH:
        raise _Opaque
    depth += 1
    if t is np.ndarray:
        if v.dtype.kind not in "biufc":
            raise _Opaque
        return ((_ARR, v.dtype, v.shape, v.tobytes()), False)
    if t is list or t is tuple:
        return ((_SEQ, t, len(v), _items(enumerate(v), basic, depth)), False)
    if t is dict:
        return ((_MAP, dict, len(v), _items([(k, x) for k, x in v.items() if _key(k, basic)], basic, depth)), False)
    if t is set or t is frozenset:
        if not all(_immutable(x, basic) for x in v):
            raise _Opaque
        return (t(v), True)  # a copy, compared by equality
    if _own(t):
        d = getattr(v, "__dict__", None)
        if d is None:
            raise _Opaque
        return ((_OBJ, t, len(d), _items(d.items(), basic, depth)), False)
    raise _Opaque


def _items(items, basic, depth: int) -> list:
    """(key, value, True) or (key, description, False) per item; the atoms, most items, without a call each."""
    return [(k, x, True) if type(x) in _ATOMS else (k, *_node(x, basic, depth)) for k, x in items]


def _immutable(v, basic) -> bool:
    t = type(v)
    return t in _ATOMS or isinstance(v, basic) or (t is tuple and all(_immutable(x, basic) for x in v))


def _key(k, basic) -> bool:
    if not _immutable(k, basic):
        raise _Opaque
    return True


def _same(node: tuple, v) -> bool:
    kind = node[0]
    if kind is _ARR:
        return type(v) is np.ndarray and v.dtype == node[1] and v.shape == node[2] and v.tobytes() == node[3]
    if type(v) is not node[1]:
        return False
    d = v if kind is not _OBJ else v.__dict__  # a sequence by index, a dict or an object's attributes by key
    if len(d) != node[2]:
        return False
    try:
        for k, exp, atom in node[3]:
            x = d[k]
            if atom:
                if x is not exp and (type(x) is not type(exp) or x != exp):
                    return False
            elif not _same(exp, x):
                return False
    except KeyError:  # a key gone (and another come: the lengths are equal)
        return False
    return True


_OWN: dict[type, bool] = {}


def _own(t: type) -> bool:
    """A class of adaptcomp's, every base of it adaptcomp's or Python's (a user's subclass is not)."""
    own = _OWN.get(t)
    if own is None:
        own = _OWN[t] = (
            all((k.__module__ or "").split(".")[0] in ("adaptcomp", "builtins", "abc") for k in t.__mro__)
            and t.__module__.split(".")[0] == "adaptcomp"
        )
    return own
