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
import difflib
import re
from collections.abc import Mapping

import sympy as sp

from . import _validate as check
from .errors import FormulaError

MAX_LENGTH = 2000
MAX_DEPTH = 100  # the deepest nesting of operations and calls
MAX_EXPONENT = 1000  # the largest |exponent| of a power
MAX_MAGNITUDE = 1e300  # the largest number a formula may hold (beyond it, doubles overflow)

# name -> (sympy constructor, allowed numbers of arguments; None = two or more)
FUNCTIONS: dict[str, tuple] = {
    "sign": (sp.sign, (1,)),
    "sgn": (sp.sign, (1,)),  # the paper's name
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


WINDOW = 60  # the characters of a long formula shown around the position of an error


def _cut(text: str, pos: int) -> tuple[str, int]:
    """The part of a long formula around ``pos``, and the position in it."""
    if len(text) <= WINDOW:
        return text, pos
    start = max(0, min(pos - WINDOW // 2, len(text) - WINDOW))
    part = text[start : start + WINDOW]
    head, tail = ("..." if start else ""), ("..." if start + WINDOW < len(text) else "")
    return head + part + tail, pos - start + len(head)


def _caret(text: str, pos: int) -> str:
    part, at = _cut(text, pos)
    return f"    {part}\n    {' ' * at}^"


def _fail(what: str, text: str, pos: int, reason: str, allowed: str = "") -> FormulaError:
    shown = repr(text) if len(text) <= WINDOW else f"of {len(text)} characters"
    msg = f"{what} {shown}: {reason} at position {pos + 1}\n{_caret(text, pos)}"
    if allowed:
        msg += f"\n{allowed}"
    return FormulaError(msg, formula=text, position=pos)


def _allowed_names(symbols: Mapping[str, sp.Symbol]) -> str:
    names = sorted(symbols) + sorted(CONSTANTS)  # never empty: the constants (pi) are always allowed
    return (
        f"allowed names: {', '.join(names)}; "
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
        raise FormulaError(f"{what} must be a text formula such as 'x1*x2', got {check.show(text)}",
                           formula=check.show(text))  # fmt: skip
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
    lead = len(text) - len(text.lstrip())
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        # Python's column is 1-based in the stripped text, and 0 where the formula ended too early ("x1 +"):
        # there, the error is at its last character
        pos = lead + exc.offset - 1 if exc.offset else len(text.rstrip()) - 1
        reason = "nested too deeply" if "nested" in str(exc.msg) else "syntax error"
        raise _fail(what, text, min(max(pos, 0), len(text) - 1), reason, allowed) from None
    except (RecursionError, MemoryError):
        raise _fail(what, text, 0, f"nested too deeply (at most {MAX_DEPTH} levels)") from None
    _check_depth(tree.body, lambda pos, reason: _fail(what, text, lead + pos, reason))

    def build(node: ast.AST) -> sp.Expr:
        pos = lead + getattr(node, "col_offset", 0)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise _fail(what, text, pos, f"the constant {node.value!r} is not a number", allowed)
            if isinstance(node.value, int):
                return sp.Integer(node.value)
            # exact decimal reading: "0.3" is 3/10, printed back as the double 0.3 (sympy reads every form of
            # Python's float literals: 1., .5, 1e5, 5E+2, once the underscores are dropped)
            literal = ast.get_source_segment(text.strip(), node) or repr(node.value)
            return sp.Rational(literal.replace("_", ""))
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            if node.id in FUNCTIONS:
                raise _fail(what, text, pos, f"the function {node.id!r} needs arguments in parentheses", allowed)
            raise _fail(what, text, pos, f"unknown name {node.id!r}{_did_you_mean(node.id, {**symbols, **CONSTANTS})}",
                        allowed)  # fmt: skip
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
            if isinstance(node.op, ast.Pow):
                _check_power(a, b, lambda reason: _fail(what, text, lead + node.left.end_col_offset, reason))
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
                raise _fail(what, text, pos, f"{name!r} is {kind}{_did_you_mean(name, FUNCTIONS)}", allowed)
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
        raise FormulaError(f"{what} {check.show(text)} is undefined (it evaluates to infinity or NaN)", formula=text)
    for number in expr.atoms(sp.Number):
        if abs(number) > MAX_MAGNITUDE:
            raise FormulaError(
                f"{what} {check.show(text)} holds a number beyond {MAX_MAGNITUDE:g}, which a double cannot hold",
                formula=text,
            )
    bad = _not_real(expr)
    if bad is not None:
        raise FormulaError(
            f"{what} {check.show(text)} is not real: {sp.sstr(bad)} = {sp.sstr(sp.N(bad, 6))}; "
            "formulas must have real values",
            formula=text,
        )
    return expr


def _did_you_mean(name: str, known) -> str:
    """'; did you mean 'sign'?' for a close known name, else ''."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _check_depth(root: ast.AST, fail) -> None:
    """Refuse a tree nested deeper than MAX_DEPTH (walked without recursion)."""
    stack = [(root, 1, 0)]
    while stack:
        node, depth, where = stack.pop()
        where = getattr(node, "col_offset", where)  # an operator or a name's context has none: its parent's
        if depth > MAX_DEPTH:
            raise fail(where, f"nested too deeply (at most {MAX_DEPTH} levels)")
        stack.extend((child, depth + 1, where) for child in ast.iter_child_nodes(node))


def _check_power(base: sp.Expr, exponent: sp.Expr, fail) -> None:
    """Refuse a power that would build a huge number (sympy evaluates 9**9**9 exactly, for minutes)."""
    if exponent.is_Number:
        if abs(exponent) > MAX_EXPONENT:
            raise fail(f"the exponent {_short(exponent)} is too large (at most {MAX_EXPONENT} in magnitude)")
        if base.is_Number and base != 0:
            digits = abs(float(exponent)) * abs(sp.log(abs(base), 10).evalf(15))
            if digits > 300:
                raise fail(f"this power is about 10^{float(digits):.0f}, beyond what a double can hold")


def _short(number: sp.Expr) -> str:
    text = sp.sstr(number)
    return text if len(text) <= 20 else f"{text[:6]}...({len(text)} digits)"


def _not_real(expr: sp.Expr) -> sp.Expr | None:
    """The first constant part of expr (no symbols) whose value is not real, or None."""
    stack = [expr]
    while stack:
        node = stack.pop()
        if node.is_number and not node.is_Atom or node is sp.I:
            value = sp.N(node, 15)
            if not value.is_real and value.is_finite is not False and sp.im(value) != 0:
                return node
            continue
        stack.extend(node.args)
    return None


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
            f"{field} must be a table of named numbers such as {{a = 1.0}}, got {check.show(constants)}",
            formula=repr(constants),
            field=field,
        )
    out: dict[str, sp.Symbol] = {}
    for name, value in (constants or {}).items():
        key = f"{field}.{name}"
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            raise FormulaError(
                f"the constant name {check.show(name)} is not a valid name (a letter, then letters, digits or '_')",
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
