"""A law class's own code, as part of its structure: for a law written outside adaptcomp (in a notebook, say),
the digest of its methods' code with the numbers and texts they read from closures, module constants and class
attributes, so that a class defined again with other equations is another structure
(:meth:`adaptcomp.laws.base.Law.structure`)."""

from __future__ import annotations

import hashlib
import marshal
import types
from typing import Any

_PLAIN = (int, float, complex, str, bytes, bool, type(None))


def user_code(cls: type) -> str:
    """A digest of the code of ``cls`` and of its bases that are not adaptcomp's ("" for adaptcomp's own
    laws: the kernel cache already hashes adaptcomp's files).

    Each method's code object counts, with the plain values (numbers, texts, short tuples of them) of its
    closure and of the module globals it names, the user's functions among them (their code, the same
    way), and the class's own plain attributes: what a notebook changes when it redefines a law.  Read
    on every call, as a global may change between two runs.
    """
    digest, own, seen = hashlib.sha256(), False, set()
    for k in cls.__mro__:
        if not _users(k):
            continue
        own = True
        for name, value in sorted(vars(k).items()):
            funcs = [value.fget, value.fset] if isinstance(value, property) else [getattr(value, "__func__", value)]
            funcs = [f for f in funcs if isinstance(f, types.FunctionType)]  # a static/classmethod's function too
            for func in funcs:
                digest.update(name.encode())
                _code_digest(func, digest, seen)
            if not funcs and not name.startswith("__") and _plain(value):
                digest.update(f"{name}={value!r};".encode())
    return digest.hexdigest()[:16] if own else ""


_LIBRARIES = ("adaptcomp", "abc", "builtins", "sympy", "numpy", "scipy")


def _users(obj) -> bool:
    """A class or function of the user's, not of adaptcomp or a library it builds on."""
    return (getattr(obj, "__module__", None) or "").split(".")[0] not in _LIBRARIES


def _code_digest(func: types.FunctionType, digest, seen: set) -> None:
    """A user's function into ``digest``: its code, and the plain values and user functions of its closure
    and of the globals it names."""
    if id(func) in seen:
        return
    seen.add(id(func))
    code = func.__code__
    digest.update(marshal.dumps(code))
    cells = [c.cell_contents for c in func.__closure__ or () if _filled(c)]
    named = [(g, func.__globals__[g]) for g in sorted(_names(code)) if g in func.__globals__]
    digest.update(repr([v for v in cells if _plain(v)] + [(g, v) for g, v in named if _plain(v)]).encode())
    for v in cells + [v for _, v in named]:
        if isinstance(v, types.FunctionType) and _users(v):
            _code_digest(v, digest, seen)


def _plain(value: Any) -> bool:
    """A number, a text or a short sequence of them (a long data table is not read on every call)."""
    if isinstance(value, (tuple, list, frozenset)):
        return len(value) <= 64 and all(_plain(v) for v in value)
    return isinstance(value, _PLAIN)


def _filled(cell) -> bool:
    try:
        cell.cell_contents  # noqa: B018 - reading it is the test
    except ValueError:  # an empty cell
        return False
    return True


def _names(code) -> set[str]:
    """The global names a code object and its nested code objects read."""
    out = set(code.co_names)
    for c in code.co_consts:
        if hasattr(c, "co_names"):
            out |= _names(c)
    return out
