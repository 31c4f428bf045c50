"""Bad inputs to the mathematical core: each gets its own error, naming its field, with its message.

A table of (a call, the error class, the field, what the message says), so that the
field of every refusal is pinned: scenario files and sweeps key their messages by it.
"""

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import FormulaError, InputError, NotApplicable
from adaptcomp.expr import constant_symbols, parse, state_symbols
from adaptcomp.kernel.loop import assemble, assemble_with_values
from adaptcomp.kernel.metrics import resolve_options

CASE = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
COULOMB = ac.Plant(order=2, basis=["sign(x2)"], theta=[0.3])
K = ac.LinearizingControl(gains=[10, 5])
REF = ac.Reference("cos(t)")
X = {f"x{i + 1}": s for i, s in enumerate(state_symbols(2))}

CASES = {
    # control
    "poles not numbers": (
        lambda: ac.gains_from_poles(["a", "b"]),
        InputError,
        "poles",
        "poles[0] must be a number, got 'a'",
    ),
    "poles empty": (lambda: ac.gains_from_poles([]), InputError, "poles", "poles must be a non-empty list of numbers"),
    "poles nested": (lambda: ac.gains_from_poles([[-1, -2]]), InputError, "poles", "poles[0] must be a number"),
    "poles infinite": (lambda: ac.gains_from_poles([-np.inf, -1]), InputError, "poles", "poles must be finite"),
    "pole at 0": (lambda: ac.gains_from_poles([0.0, -1]), InputError, "poles", "poles must all have a negative real"),
    "lone complex pole": (lambda: ac.gains_from_poles([-1 + 1j, -2]), InputError, "poles", "complex poles must come"),
    "gains and poles": (
        lambda: ac.LinearizingControl(gains=[1, 2], poles=[-1, -2]),
        InputError,
        "gains",
        "give either gains=[k1, ..., kn] or poles=[p1, ..., pn], not both",
    ),
    "neither": (lambda: ac.LinearizingControl(), InputError, "gains", "give either gains=[k1, ..., kn] or poles"),
    "unstable gains": (
        lambda: ac.LinearizingControl(gains=[0, 1]),
        InputError,
        "gains",
        "gains [0.0, 1.0] do not make A",
    ),
    "P of another order": (lambda: K.P(3), InputError, "gains", "the control has 2 gains but the plant has order 3"),
    "order mismatch": (
        lambda: ac.LinearizingControl(poles=[-1]).check_order(2),
        InputError,
        "poles",
        "the control has 1 gains (k = [1.0]) but the plant has order 2; give 2 gains or 2 poles",
    ),
    "Q not SPD": (lambda: ac.LinearizingControl(gains=[10, 5], Q=[[1, 0], [0, -1]]), InputError, "Q", "Q must be"),
    # metrics
    "unknown metric option": (
        lambda: resolve_options(0, 1, after=0.5, tolerance=1),
        InputError,
        "tolerance",
        "unknown metric option 'tolerance'; the options are: after, tol, theta_tol",
    ),
    "tol 0": (lambda: resolve_options(0, 1, tol=0), InputError, "tol", "tol must be > 0, got 0.0"),
    "after text": (lambda: resolve_options(0, 1, after="x"), InputError, "after", "after must be a real number"),
    # laws
    "theta_hat0 size": (
        lambda: assemble(CASE, K, ac.laws.Huang(theta_hat0=[1, 2]), REF),
        InputError,
        "theta_hat0",
        "theta_hat0 has 2 values but the basis has 3 functions",
    ),
    "q not a formula": (lambda: ac.laws.Huang(q=[1]), InputError, "q", "q must be a formula such as '1'"),
    "q uses x3": (
        lambda: assemble(CASE, K, ac.laws.Huang(q="1 + x3"), REF),
        InputError,
        "q",
        "huang gain q(x) '1 + x3' uses x3, but the plant has order 2",
    ),
    "q zero": (
        lambda: assemble(CASE, K, ac.laws.Huang(q="0"), REF),
        InputError,
        "q",
        "huang gain q must be > 0 (condition (18)), got q = 0",
    ),
    "q negative somewhere": (
        lambda: assemble(CASE, K, ac.laws.Huang(q="x2"), REF),
        InputError,
        "q",
        "huang gain q(x) = 'x2' must be > 0 for every x (condition (18)); at x = ",
    ),
    "q number is a formula": (lambda: ac.laws.Huang(q=2).q, None, None, "2"),
    "g not text": (lambda: ac.laws.YazdizadehKhorasani(g=2), InputError, "g", "yazdizadeh_khorasani: g must be a"),
    "g constant": (lambda: ac.laws.LiaoChien(g="2"), InputError, "g", "liao_chien: g(v) = '2' does not depend on v"),
    "g bad formula": (lambda: ac.laws.LiaoChien(g="v +"), FormulaError, "g", "liao_chien g(v) 'v +': syntax error"),
    "g not finite": (
        lambda: assemble(COULOMB, K, ac.laws.YazdizadehKhorasani(g="log(v)"), REF),
        InputError,
        "g",
        "yazdizadeh_khorasani: g(v) = 'log(v)' is not finite at v = 0",
    ),
    "observer constant named v": (
        lambda: ac.laws.YazdizadehKhorasani(g="v", constants={"v": 1.0}),
        FormulaError,
        "constants.v",
        "the constant name 'v' is reserved (reserved: pi, v and the function",
    ),
    "k_min above k_max": (
        lambda: ac.laws.LiaoChien(k_min=3, k_max=2),
        InputError,
        "k_min",
        "k_min = 3 must be <= k_max = 2",
    ),
    "coulomb on the case study": (
        lambda: assemble(CASE, K, ac.laws.LiaoChien(), REF),
        NotApplicable,
        "law",
        "law 'liao_chien' estimates one Coulomb coefficient",
    ),
    "unknown law": (lambda: ac.laws.make("nope"), InputError, "law", "unknown law 'nope'; the laws are: "),
    # loop
    "plant type": (
        lambda: assemble("plant", K, ac.laws.Huang(), REF),
        InputError,
        "plant",
        "plant must be an adaptcomp.Plant, got str",
    ),
    "control type": (
        lambda: assemble(CASE, None, ac.laws.Huang(), REF),
        InputError,
        "control",
        "control must be an adaptcomp.LinearizingControl, got NoneType",
    ),
    "law type": (lambda: assemble(CASE, K, "huang", REF), InputError, "law", "law must be an adaptcomp law"),
    "reference type": (
        lambda: assemble(CASE, K, ac.laws.Huang(), "cos(t)"),
        InputError,
        "reference",
        "reference must be an adaptcomp.Reference or ReferenceModel, got str",
    ),
    "pack size": (
        lambda: assemble_with_values(CASE, K, ac.laws.Huang(), REF).loop.pack(
            {**assemble_with_values(CASE, K, ac.laws.Huang(), REF).values, "theta": np.zeros(2)}
        ),
        InputError,
        "theta",
        "parameter theta has 2 values, the compiled loop expects 3",
    ),
    # expr
    "constant name": (
        lambda: constant_symbols({"1a": 1.0}, field="constants", reserved=set()),
        FormulaError,
        "constants.1a",
        "the constant name '1a' is not a valid name",
    ),
    "reserved constant": (
        lambda: constant_symbols({"sin": 1.0}, field="constants", reserved={"t"}),
        FormulaError,
        "constants.sin",
        "the constant name 'sin' is reserved (reserved: pi, t and the function",
    ),
    "constant value": (
        lambda: constant_symbols({"a": "x"}, field="constants", reserved=set()),
        InputError,
        "constants.a",
        "constants.a must be a real number, got 'x'",
    ),
    "constants not a table": (
        lambda: constant_symbols([1], field="constants", reserved=set()),
        FormulaError,
        "constants",
        "constants must be a table of named numbers",
    ),
    "formula not text": (
        lambda: parse(3, X, what="phi1"),
        FormulaError,
        None,
        "phi1 must be a text formula such as 'x1*x2', got 3",
    ),
    "formula too long": (
        lambda: parse("x1+" * 700 + "x1", X, what="phi1"),
        FormulaError,
        None,
        "phi1 is 2102 characters long; at most 2000 are allowed",
    ),
    "formula undefined": (
        lambda: parse("log(0)", X, what="phi1"),
        FormulaError,
        None,
        "phi1 'log(0)' is undefined (it evaluates to infinity or NaN)",
    ),
    "function without call": (
        lambda: parse("x1 + sin", X, what="phi1"),
        FormulaError,
        None,
        "phi1 'x1 + sin': the function 'sin' needs arguments in parentheses at position 6",
    ),
    "a variable called": (
        lambda: parse("x1(2)", X, what="phi1"),
        FormulaError,
        None,
        "phi1 'x1(2)': 'x1' is a variable, not a function at position 1",
    ),
    "max of one": (
        lambda: parse("max(x1)", X, what="phi1"),
        FormulaError,
        None,
        "phi1 'max(x1)': max() takes two or more arguments, got 1 at position 1",
    ),
    "text constant": (
        lambda: parse("x1 + True", X, what="phi1"),
        FormulaError,
        None,
        "phi1 'x1 + True': the constant True is not a number at position 6",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_bad_input_is_refused_naming_its_field(name):
    call, kind, field, message = CASES[name]
    if kind is None:  # not an error: the value that comes back
        assert call() == message
        return
    with pytest.raises(kind) as err:
        call()
    assert type(err.value) is kind
    assert err.value.field == field
    assert str(err.value).startswith(message), str(err.value)
