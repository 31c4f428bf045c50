"""The exported controller in fixed point: integer-only C99 for a part without an FPU (issue 27, "Fixed point").

The program is the exported controller's (:func:`adaptcomp.kernel.sampled_code.controller_items` and the sample
program's stages), with the parameters as constants, printed a fourth time: every signal is an ``int32_t``
holding value * 2^f, with f its own fraction length, and every operation is integer arithmetic that rounds
(half away from zero) and saturates at +-(2^31 - 1).  ``sign``, the comparisons, the selects and the clips are
exact.  There is no libm: the reference is an input, and a law or basis that needs a function (exp, sin, sqrt)
is refused, naming it.

The fraction lengths come from the ranges of the scenario's own run of this law, replayed through
:class:`adaptcomp.Controller` and evaluated node by node (:func:`ranges`):

* ``int32`` (the default): each node gets the longest fraction for which ``margin`` times its largest
  magnitude in the run still fits (2 bits of headroom by default); a constant, the longest that holds it;
* ``q<m>.<f>`` (m + f = 31, e.g. ``q15.16``): every signal has f fraction bits, and an export where a signal of
  the run reaches 2^m is refused, naming the signal.

The header states each input's, output's and state's format and range.  The state counts the saturations
(``saturations``): none in the scenario's own run, by construction of the formats.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from .. import _validate as check
from ..errors import ContractError, InputError, NotApplicable
from ..kernel.program import Clip

__all__ = ["FixedFormat", "parse_format", "to_ir", "Evaluator", "Printer", "helpers", "frac_for", "const_frac"]

INT_MAX = 2**31 - 1
MARGIN = 4.0  # the headroom of a signal beyond its largest magnitude in the run (2 bits)
_FMT = re.compile(r"^q(\d{1,2})\.(\d{1,2})$")


@dataclass(frozen=True)
class FixedFormat:
    """How the fixed-point controller scales its signals: ``per_signal`` (int32) or every signal ``frac``."""

    text: str
    frac: int | None  # None: each signal its own fraction length (int32)
    margin: float = MARGIN

    @property
    def integer_bits(self) -> int | None:
        return None if self.frac is None else 31 - self.frac


def parse_format(text) -> FixedFormat:
    """``"int32"`` (a fraction length per signal, from its range) or ``"q<m>.<f>"`` with m + f = 31."""
    if not isinstance(text, str):
        raise InputError(f"fixed must be 'int32' or a format q<m>.<f> with m + f = 31 (e.g. 'q15.16'), got "
                         f"{check.show(text)}", field="fixed")  # fmt: skip
    if text == "int32":
        return FixedFormat(text, None)
    m = _FMT.match(text)
    if m is None or int(m.group(1)) + int(m.group(2)) != 31:
        raise InputError(f"unknown fixed-point format {text!r}: give 'int32' (each signal's fraction length from its "
                         "range in the scenario's run, the default) or q<m>.<f> with m + f = 31 (a sign bit, m "
                         "integer and f fraction bits in 32), e.g. 'q15.16'", field="fixed")  # fmt: skip
    return FixedFormat(text, int(m.group(2)))


# -- the program as a tree of integer operations ------------------------------------------------------------------

_CMP = {sp.StrictLessThan: "<", sp.LessThan: "<=", sp.StrictGreaterThan: ">", sp.GreaterThan: ">=",
        sp.Equality: "==", sp.Unequality: "!="}  # fmt: skip


def to_ir(expr, where: str):
    """A sympy expression as nested tuples of the operations the fixed-point printer knows; ``where`` names the
    signal in a refusal."""
    e = sp.sympify(expr)
    if isinstance(e, sp.Symbol):
        return ("sym", e.name)
    if e is sp.true or e is sp.false:
        return ("bool", bool(e))
    if e.is_Number:
        v = float(e)
        if not math.isfinite(v):
            raise NotApplicable(f"the fixed-point controller cannot hold the constant {e} of {where}", field="fixed")
        return ("const", v)
    if isinstance(e, sp.Add):
        terms = [to_ir(a, where) for a in e.args]
        out = terms[0]
        for t in terms[1:]:
            out = ("add", out, t)
        return out
    if isinstance(e, sp.Mul):
        coeff, factors = e.as_coeff_mul()
        num, den = [], []
        for f in factors:
            if isinstance(f, sp.Pow) and f.exp.is_Integer and f.exp < 0:
                den.append(sp.Pow(f.base, -f.exp))
            else:
                num.append(f)
        out = _product([to_ir(f, where) for f in num]) if num else ("const", 1.0)
        if den:
            out = ("div", out, _product([to_ir(f, where) for f in den]))
        if coeff == -1:
            return ("neg", out)
        if coeff != 1:
            return ("mul", out, ("const", float(coeff)))
        return out
    if isinstance(e, sp.Pow):
        if e.exp.is_Integer and e.exp > 0:
            return _product([to_ir(e.base, where)] * int(e.exp))
        if e.exp.is_Integer and e.exp < 0:
            return ("div", ("const", 1.0), _product([to_ir(e.base, where)] * int(-e.exp)))
        raise NotApplicable(f"the fixed-point controller has no libm: {sp.sstr(e)} in {where} is a power that is not "
                            "an integer one; choose a law and basis without it, or export in floating point",
                            field="fixed")  # fmt: skip
    if isinstance(e, sp.sign):
        return ("sign", to_ir(e.args[0], where))
    if isinstance(e, sp.Abs):
        return ("abs", to_ir(e.args[0], where))
    if isinstance(e, (sp.Min, sp.Max)):
        op = "min" if isinstance(e, sp.Min) else "max"
        args = [to_ir(a, where) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = (op, out, a)
        return out
    if isinstance(e, Clip):
        x, lo, hi = (to_ir(a, where) for a in e.args)
        return ("min", ("max", x, lo), hi)
    if isinstance(e, sp.Heaviside):
        x = to_ir(e.args[0], where)
        h0 = to_ir(e.args[1], where) if len(e.args) > 1 else ("const", 0.5)
        zero = ("const", 0.0)
        return ("sel", ("cmp", ">", x, zero), ("const", 1.0), ("sel", ("cmp", "<", x, zero), zero, h0))
    if isinstance(e, sp.Piecewise):
        pieces = list(e.args)
        if pieces[-1][1] is not sp.true:
            raise ContractError(f"a Piecewise of {where} without an 'otherwise' branch")
        out = to_ir(pieces[-1][0], where)
        for value, cond in reversed(pieces[:-1]):
            out = ("sel", to_ir(cond, where), to_ir(value, where), out)
        return out
    if type(e) in _CMP:
        return ("cmp", _CMP[type(e)], to_ir(e.lhs, where), to_ir(e.rhs, where))
    if isinstance(e, (sp.And, sp.Or)):
        op = "and" if isinstance(e, sp.And) else "or"
        args = [to_ir(a, where) for a in sorted(e.args, key=sp.default_sort_key)]
        out = args[0]
        for a in args[1:]:
            out = (op, out, a)
        return out
    if isinstance(e, sp.Not):
        return ("not", to_ir(e.args[0], where))
    name = type(e).__name__
    raise NotApplicable(f"the fixed-point controller has no libm: {name}(...) in {where} ({sp.sstr(e)[:80]}) is not "
                        "integer arithmetic; choose a law and basis without it, or export in floating point",
                        field="fixed")  # fmt: skip


def _product(parts):
    out = parts[0]
    for p in parts[1:]:
        out = ("mul", out, p)
    return out


_BOOL = {"cmp", "and", "or", "not", "bool"}


def is_bool(node) -> bool:
    return node[0] in _BOOL


# -- the ranges of a run ------------------------------------------------------------------------------------------


class Evaluator:
    """Evaluates the program's trees on arrays (one value per sample) and keeps each node's largest magnitude,
    and the signal (an assignment's target) it was first seen in."""

    def __init__(self):
        self.peak: dict[tuple, float] = {}
        self.owner: dict[tuple, str] = {}

    def run(self, node, env: dict[str, np.ndarray], owner: str, memo: dict | None = None):
        memo = {} if memo is None else memo
        return self._ev(node, env, owner, memo, None)

    def _ev(self, node, env, owner, memo, mask):
        """The node's values on every sample; its peak over the samples where it is used (``mask``: a select's
        branch only where the select takes it, as the C evaluates it only there)."""
        kind = node[0]
        if kind == "sel":
            c = self._ev(node[1], env, owner, memo, mask)
            c = np.broadcast_to(np.asarray(c, dtype=bool), np.shape(c))
            on = c if mask is None else (mask & c)
            off = ~c if mask is None else (mask & ~c)
            args = [c, self._ev(node[2], env, owner, memo, on), self._ev(node[3], env, owner, memo, off)]
        elif kind in ("sym", "const", "bool"):
            args = None
        else:
            args = [self._ev(x, env, owner, memo, mask) if isinstance(x, tuple) else x for x in node[1:]]
        v = memo.get(node)
        if v is None:
            if kind == "sym":
                if node[1] not in env:
                    raise NotApplicable(f"the fixed-point controller uses {node[1]}, which it does not have (in "
                                        f"{owner})", field="fixed")  # fmt: skip
                v = np.asarray(env[node[1]], dtype=float)
            elif kind == "const":
                v = np.float64(node[1])
            elif kind == "bool":
                v = np.bool_(node[1])
            else:
                with np.errstate(all="ignore"):
                    v = _OPS[kind](*args)
            memo[node] = v
        if not is_bool(node):
            used = np.abs(np.asarray(v, dtype=float))
            if mask is not None and used.shape == np.shape(mask) and mask.any():
                used = used[mask]  # a branch never taken in the run keeps the range of all its values (the
                # adaptation gate's seat, taken only at a resume, evaluated at the run's estimates)
            m = float(used.max()) if used.size else 0.0
            if not math.isfinite(m):
                raise ContractError(f"{owner}: a node of the program is not finite in the scenario's run")
            if m > self.peak.get(node, -1.0):
                self.peak[node] = m
            self.owner.setdefault(node, owner)
        return v


def _cmp(op, a, b):
    return {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal, "==": np.equal,
            "!=": np.not_equal}[op](a, b)  # fmt: skip


_OPS = {
    "add": np.add, "neg": np.negative, "mul": np.multiply, "div": np.divide, "sign": np.sign, "abs": np.abs,
    "min": np.minimum, "max": np.maximum, "sel": lambda c, a, b: np.where(c, a, b), "cmp": _cmp,
    "and": np.logical_and, "or": np.logical_or, "not": np.logical_not,
}  # fmt: skip


def frac_for(peak: float, margin: float) -> int:
    """The longest fraction length f for which margin * peak * 2^f fits in an int32 (peak 0: as for 1)."""
    m = (peak if peak > 0 else 1.0) * margin
    return max(-30, min(60, math.floor(math.log2(INT_MAX / m))))


def const_frac(v: float) -> int:
    """The longest fraction length that holds the constant v in an int32."""
    return 30 if v == 0 else max(-30, min(62, math.floor(math.log2(INT_MAX / abs(v)))))


# -- the printer ---------------------------------------------------------------------------------------------------


@dataclass
class Printer:
    """C of the trees: each node an int32_t at its own fraction length (``frac``), a boolean an int."""

    fmt: FixedFormat
    peak: dict[tuple, float]
    sym_frac: dict[str, int]  # every symbol's (input's, local's) fraction length
    names: dict[str, str] = field(default_factory=dict)  # symbol -> its C text
    owner: dict[tuple, str] = field(default_factory=dict)

    def frac(self, node) -> int:
        kind = node[0]
        if kind == "sym":
            return self.sym_frac[node[1]]
        if kind == "const":
            return const_frac(node[1])
        if self.fmt.frac is not None:
            return self.fmt.frac
        return frac_for(self.peak.get(node, 0.0), self.fmt.margin)

    def at(self, node, f: int) -> str:
        """The node's value as an int32_t at fraction length f."""
        if node[0] == "const":
            return _lit(node[1], f)
        own = self.frac(node)
        text = self.natural(node)
        return text if own == f else f"fc_q((int64_t){text}, {own - f}, ns)"

    def wide(self, node, f: int) -> str:
        """The node's value as an int64_t at fraction length f, not saturated (f - its own <= 31)."""
        if node[0] == "const":
            q = round(node[1] * 2.0**f)
            return f"INT64_C({q})" if q >= 0 else f"(-INT64_C({-q}))"
        own = self.frac(node)
        text = self.natural(node)
        if f == own:
            return f"(int64_t){text}"
        if f > own:
            return f"((int64_t){text} * (INT64_C(1) << {f - own}))"
        return f"fc_shr((int64_t){text}, {own - f})"

    def common(self, a, b, f_out: int | None = None) -> int:
        """A fraction length both a and b are exact at in int64 (within 31 bits of each), and f_out if it can
        (a zero constant is exact at any)."""
        fs = [self.frac(x) for x in (a, b) if not (x[0] == "const" and x[1] == 0)]
        if not fs:
            return 0 if f_out is None else f_out
        want = max(fs) if f_out is None else max(*fs, f_out)
        return min(want, min(fs) + 31)

    def natural(self, node) -> str:
        """The node's value as an int32_t at its own fraction length (or an int, for a condition)."""
        kind = node[0]
        f = None if is_bool(node) else self.frac(node)
        if kind == "sym":
            return self.names[node[1]]
        if kind == "const":
            return _lit(node[1], f)
        if kind == "bool":
            return "1" if node[1] else "0"
        if kind == "neg":
            return f"fc_neg({self.at(node[1], f)})"
        if kind == "add":
            F = self.common(node[1], node[2], f)
            return f"fc_q({self.wide(node[1], F)} + {self.wide(node[2], F)}, {F - f}, ns)"
        if kind == "mul":
            a, b = node[1], node[2]
            fa, fb = self.frac(a), self.frac(b)
            return f"fc_q((int64_t){self.at(a, fa)} * (int64_t){self.at(b, fb)}, {fa + fb - f}, ns)"
        if kind == "div":
            a, b = node[1], node[2]
            fa, fb = self.frac(a), self.frac(b)
            return f"fc_div((int64_t){self.at(a, fa)}, {self.at(b, fb)}, {f + fb - fa}, ns)"
        if kind == "sign":
            a = node[1]
            return f"fc_sign({self.at(a, self.frac(a))}, {_lit(1.0, f)})"  # its argument computed once
        if kind == "abs":
            return f"fc_abs({self.at(node[1], f)})"
        if kind in ("min", "max"):
            F = self.common(node[1], node[2], f)
            return f"fc_q(fc_{kind}64({self.wide(node[1], F)}, {self.wide(node[2], F)}), {F - f}, ns)"
        if kind == "sel":
            return f"({self.natural(node[1])} ? {self.at(node[2], f)} : {self.at(node[3], f)})"
        if kind == "cmp":
            F = self.common(node[2], node[3])
            return f"({self.wide(node[2], F)} {node[1]} {self.wide(node[3], F)})"
        if kind in ("and", "or"):
            op = "&&" if kind == "and" else "||"
            return f"({self.natural(node[1])} {op} {self.natural(node[2])})"
        if kind == "not":
            return f"(!{self.natural(node[1])})"
        raise ContractError(f"the fixed-point printer does not know {kind}")


def _lit(v: float, f: int) -> str:
    """An int32 literal of v at fraction length f, saturated."""
    q = round(v * 2.0**f)
    q = max(-INT_MAX, min(INT_MAX, q))
    return f"INT32_C({q})" if q >= 0 else f"(-INT32_C({-q}))"


_HELPERS = r"""
/* value * 2^-s rounded half away from zero (s > 0), or value * 2^-s (s <= 0), saturated to +-(2^31 - 1);
   each saturation counts in *ns.  Only non-negative values are shifted: C99 defines those shifts. */
static int32_t fc_q(int64_t v, int s, uint32_t *ns)
{
    if (s > 0) {
        if (s > 62)
            v = 0;
        else {
            const int64_t h = INT64_C(1) << (s - 1);
            v = v >= 0 ? (v + h) >> s : -((-v + h) >> s);
        }
    } else if (s < 0) {
        const int up = -s;
        if (v != 0 && (up > 31 || (v > 0 ? v : -v) > (INT64_C(0x7fffffff) >> up))) {
            ++*ns;
            return v > 0 ? INT32_MAX : -INT32_MAX;
        }
        v = v * (INT64_C(1) << up);
    }
    if (v > INT32_MAX) {
        ++*ns;
        return INT32_MAX;
    }
    if (v < -INT32_MAX) {
        ++*ns;
        return -INT32_MAX;
    }
    return (int32_t)v;
}

/* v * 2^-s rounded half away from zero, s > 0, in int64 */
static int64_t fc_shr(int64_t v, int s)
{
    const int64_t h = INT64_C(1) << (s - 1);
    return v >= 0 ? (v + h) >> s : -((-v + h) >> s);
}

/* a / b * 2^d, truncated toward zero (C99's division), saturated; b = 0 saturates to a's sign */
static int32_t fc_div(int64_t a, int32_t b, int d, uint32_t *ns)
{
    const int up = d > 31 ? 31 : (d > 0 ? d : 0);
    if (b == 0) {
        if (a == 0)
            return 0;
        ++*ns;
        return a > 0 ? INT32_MAX : -INT32_MAX;
    }
    return fc_q((a * (INT64_C(1) << up)) / (int64_t)b, up - d, ns);
}

static int32_t fc_neg(int32_t a) { return a == INT32_MIN ? INT32_MAX : -a; }  /* INT32_MIN: from an input only */
static int32_t fc_abs(int32_t a) { return a < 0 ? fc_neg(a) : a; }
static int32_t fc_sign(int32_t a, int32_t one) { return a > 0 ? one : (a < 0 ? -one : 0); }
static int64_t fc_min64(int64_t a, int64_t b) { return a < b ? a : b; }
static int64_t fc_max64(int64_t a, int64_t b) { return a > b ? a : b; }
"""


def helpers(text: str) -> str:
    """The helper functions (above) that the C text calls, in their order (static: file-local, whatever the
    export's prefix)."""
    out = []
    blocks = _HELPERS.strip().split("\n\n")
    singles = []
    for b in blocks:
        if b.startswith("static int32_t fc_neg"):
            singles += b.split("\n")
        else:
            singles.append(b)
    for b in singles:
        name = re.search(r"static \w+ (fc_\w+)\(", b).group(1)
        if (name + "(") in text or name == "fc_q" or (name == "fc_neg" and "fc_abs(" in text):
            out.append(b)
    return "\n\n".join(out)
