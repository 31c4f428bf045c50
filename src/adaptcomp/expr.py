"""Safe parsing of user formulas into sympy.

Users write basis functions, references and gain functions as text over
``x1..xn``, ``t`` and named constants: ``"sign(x2)"``, ``"x1*x2"``,
``"cos(2*t)"``, ``"exp(-x1**2)"``.  The text is parsed by Python's ``ast``
module (which parses but never executes) and the tree is walked against a
whitelist of operators, functions and names; the sympy expression is built
node by node.  No ``eval`` and no ``sympify`` ever sees user text.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping

import sympy as sp

from . import _validate as check
from .errors import FormulaError

MAX_LENGTH = 2000

# name -> (sympy constructor, allowed numbers of arguments; None = two or more)
FUNCTIONS: dict[str, tuple] = {
    "sign": (sp.sign, (1,)),
    "abs": (sp.Abs, (1,)),
    "sqrt": (sp.sqrt, (1,)),
    "exp": (sp.exp, (1,)),
    "log": (sp.log, (1,)),
    "sin": (sp.sin, (1,)),
    "cos": (sp.cos, (1,)),
    "tan": (sp.tan, (1,)),
    "sinh": (sp.sinh, (1,)),
    "cosh": (sp.cosh, (1,)),
    "tanh": (sp.tanh, (1,)),
    "asin": (sp.asin, (1,)),
    "acos": (sp.acos, (1,)),
    "atan": (sp.atan, (1,)),
    "atan2": (sp.atan2, (2,)),
    "min": (sp.Min, None),
    "max": (sp.Max, None),
}
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi}

_ALLOWED_CHARS = re.compile(r"[A-Za-z0-9_ \t.+\-*/(),^]")
_BINOPS = {ast.Add: sp.Add, ast.Sub: None, ast.Mult: sp.Mul, ast.Div: None, ast.Pow: sp.Pow}


def _caret(text: str, pos: int) -> str:
    return f"    {text}\n    {' ' * pos}^"


def _fail(what: str, text: str, pos: int, reason: str, allowed: str = "") -> FormulaError:
    msg = f"{what} {text!r}: {reason} at position {pos + 1}\n{_caret(text, pos)}"
    if allowed:
        msg += f"\n{allowed}"
    return FormulaError(msg, formula=text, position=pos)


def _allowed_names(symbols: Mapping[str, sp.Symbol]) -> str:
    names = sorted(symbols) + sorted(CONSTANTS)
    return (
        f"allowed names: {', '.join(names) if names else '(none)'}; "
        f"allowed functions: {', '.join(sorted(FUNCTIONS))}; "
        f"operators: + - * / ** and parentheses"
    )


def parse(text: str, symbols: Mapping[str, sp.Symbol], *, what: str = "formula") -> sp.Expr:
    """Parse ``text`` into a sympy expression over the given ``symbols``.

    Parameters
    ----------
    text : str
        The formula, e.g. ``"sign(x2)"`` or ``"cos(2*t)"``.
    symbols : mapping of str to sympy.Symbol
        The names the formula may use (states, time, named constants).
    what : str
        How the formula is called in an error message, e.g. ``"basis function 1"``.

    Raises
    ------
    FormulaError
        For a bad character, a syntax error, an unknown name or function, or a
        construct that is not an arithmetic expression.  The message names the
        formula, the position and what is allowed.
    """
    if not isinstance(text, str):
        raise FormulaError(f"{what} must be a text formula such as 'x1*x2', got {text!r}", formula=repr(text))
    allowed = _allowed_names(symbols)
    if not text.strip():
        raise FormulaError(f"{what} is empty; write a formula such as 'x1*x2'\n{allowed}", formula=text, position=0)
    if len(text) > MAX_LENGTH:
        raise FormulaError(
            f"{what} is {len(text)} characters long; at most {MAX_LENGTH} are allowed",
            formula=text[:40] + "...",
            position=MAX_LENGTH,
        )
    for i, ch in enumerate(text):
        if not _ALLOWED_CHARS.fullmatch(ch):
            raise _fail(what, text, i, f"the character {ch!r} is not allowed", allowed)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        pos = max(0, (exc.offset or 1) - 1 + (len(text) - len(text.lstrip())))
        raise _fail(what, text, min(pos, len(text) - 1), "syntax error", allowed) from None
    lead = len(text) - len(text.lstrip())

    def build(node: ast.AST) -> sp.Expr:
        pos = lead + getattr(node, "col_offset", 0)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise _fail(what, text, pos, f"the constant {node.value!r} is not a number", allowed)
            if isinstance(node.value, int):
                return sp.Integer(node.value)
            # exact decimal reading: "0.3" is 3/10, printed back as the double 0.3
            literal = ast.get_source_segment(text.strip(), node) or repr(node.value)
            try:
                return sp.Rational(literal.replace("_", ""))
            except (TypeError, ValueError):
                return sp.Float(node.value, 17)
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            if node.id in FUNCTIONS:
                raise _fail(what, text, pos, f"the function {node.id!r} needs arguments in parentheses", allowed)
            raise _fail(what, text, pos, f"unknown name {node.id!r}", allowed)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -build(node.operand)
            if isinstance(node.op, ast.UAdd):
                return build(node.operand)
            raise _fail(what, text, pos, "this operator is not allowed", allowed)
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.BitXor):
                raise _fail(
                    what,
                    text,
                    lead + node.left.end_col_offset,
                    "'^' is not a power here; write '**' for powers",
                    allowed,
                )
            if type(node.op) not in _BINOPS:
                raise _fail(what, text, pos, "this operator is not allowed", allowed)
            a, b = build(node.left), build(node.right)
            if isinstance(node.op, ast.Add):
                return a + b
            if isinstance(node.op, ast.Sub):
                return a - b
            if isinstance(node.op, ast.Mult):
                return a * b
            if isinstance(node.op, ast.Div):
                if b == 0:
                    raise _fail(what, text, pos, "division by zero", allowed)
                return a / b
            return a**b
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise _fail(what, text, pos, "only a named function may be called", allowed)
            name = node.func.id
            if name not in FUNCTIONS:
                kind = "a variable, not a function" if name in symbols else "an unknown function"
                raise _fail(what, text, pos, f"{name!r} is {kind}", allowed)
            if node.keywords:
                raise _fail(what, text, pos, f"{name}() takes no keyword arguments", allowed)
            func, arity = FUNCTIONS[name]
            nargs = len(node.args)
            if (arity is None and nargs < 2) or (arity is not None and nargs not in arity):
                need = "two or more arguments" if arity is None else f"{arity[0]} argument(s)"
                raise _fail(what, text, pos, f"{name}() takes {need}, got {nargs}", allowed)
            for a in node.args:
                if isinstance(a, ast.Starred):
                    raise _fail(what, text, lead + a.col_offset, "'*' arguments are not allowed", allowed)
            return func(*[build(a) for a in node.args])
        raise _fail(what, text, pos, f"{type(node).__name__} is not allowed in a formula", allowed)

    expr = build(tree.body)
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise FormulaError(f"{what} {text!r} is undefined (it evaluates to infinity or NaN)", formula=text)
    return expr


def state_symbols(n: int) -> list[sp.Symbol]:
    """The state symbols x1..xn, real-valued (so that d|x|/dx = sign(x))."""
    return [sp.Symbol(f"x{i + 1}", real=True) for i in range(n)]


TIME = sp.Symbol("t", real=True)


def constant_symbols(constants: Mapping[str, float] | None, *, field: str, reserved) -> dict[str, sp.Symbol]:
    """Symbols for user constants, checking their names against reserved ones.

    ``field`` is the setting that holds them (``"constants"``); an error about the
    constant NAME carries the field ``constants.NAME``.
    """
    if constants is not None and not isinstance(constants, Mapping):
        raise FormulaError(
            f"{field} must be a table of named numbers such as {{a = 1.0}}, got {constants!r}",
            formula=repr(constants),
            field=field,
        )
    out: dict[str, sp.Symbol] = {}
    for name, value in (constants or {}).items():
        key = f"{field}.{name}"
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            raise FormulaError(
                f"the constant name {name!r} is not a valid name (a letter, then letters, digits or '_')",
                formula=str(name),
                field=key,
            )
        if name in reserved or name in FUNCTIONS or name in CONSTANTS:
            raise FormulaError(
                f"the constant name {name!r} is reserved "
                f"(reserved: {', '.join(sorted(set(reserved) | set(CONSTANTS)))} and the "
                "function names)",
                formula=name,
                field=key,
            )
        check.real(key, value)
        out[name] = sp.Symbol(f"c_{name}", real=True)
    return out
