import re

import pytest
import sympy as sp

from adaptcomp.errors import FormulaError
from adaptcomp.expr import TIME, parse, state_symbols

X = state_symbols(2)
S = {"x1": X[0], "x2": X[1]}


@pytest.mark.parametrize(
    "text, expected",
    [
        ("sign(x2)", sp.sign(X[1])),
        ("x1*x2", X[0] * X[1]),
        ("exp(-x1**2)", sp.exp(-(X[0] ** 2))),
        ("0.3*x1 - 2", sp.Rational(3, 10) * X[0] - 2),
        ("max(x1, 0)", sp.Max(X[0], 0)),
        ("abs(x2) + sqrt(1 + x1**2)", sp.Abs(X[1]) + sp.sqrt(1 + X[0] ** 2)),
        ("atan2(x1, x2) * pi", sp.atan2(X[0], X[1]) * sp.pi),
    ],
)
def test_parses_whitelisted_formulas(text, expected):
    assert sp.simplify(parse(text, S) - expected) == 0


def test_reference_in_t():
    assert parse("cos(2*t)", {"t": TIME}) == sp.cos(2 * TIME)


@pytest.mark.parametrize(
    "text, needle, pos",
    [
        ("x3 + 1", "unknown name 'x3'", 1),
        ("x1 ^ 2", "write '**' for powers", 3),
        ("__import__('os')", 'character "\'" is not allowed', 12),
        ("x1; x2", "character ';' is not allowed", 3),
        ("(1).__class__", "Attribute is not allowed", 1),
        ("foo(x1)", "'foo' is an unknown function", 1),
        ("sin(x1, x2)", "sin() takes 1 argument(s), got 2", 1),
        ("x1 +", "syntax error", 4),  # ended too early: at its last character
        ("x1 +  ", "syntax error", 4),
        (")x1", "syntax error", 1),  # at the first character
        ("x1 + * 2", "syntax error", 6),
        ("  x1 + * 2", "syntax error", 8),  # leading blanks count
        ("x1 + (", "syntax error", 6),  # the parenthesis never closed
        ("x1 + 2 3", "syntax error", 8),
        ("x1 if x2 else 0", "IfExp is not allowed", 1),
        ("x1 < x2", "the character '<' is not allowed", 4),
        ("1/0", "division by zero", 1),
        ("sign", "needs arguments", 1),
    ],
)
def test_bad_formulas_name_formula_position_and_allowed(text, needle, pos):
    with pytest.raises(FormulaError) as err:
        parse(text, S, what="basis function 1")
    msg = str(err.value)
    assert needle in msg
    assert f"basis function 1 {text!r}" in msg
    if pos is not None:
        assert f"at position {pos}" in msg
    assert "allowed names: x1, x2, pi" in msg
    assert "allowed functions:" in msg and "sign" in msg


def test_never_evaluates_code(tmp_path):
    marker = tmp_path / "pwned"
    for text in [
        f"__import__('os').system('touch {marker}')",
        "exec('1')",
        "eval('1')",
        "open('/etc/passwd')",
        "().__class__.__bases__",
    ]:
        with pytest.raises(FormulaError):
            parse(text, S)
    assert not marker.exists()


def test_empty_and_non_text():
    with pytest.raises(FormulaError, match="is empty") as err:
        parse("  ", S)
    assert (err.value.formula, err.value.position) == ("  ", 0)
    with pytest.raises(FormulaError, match="must be a text formula") as err:
        parse(3, S)
    assert (err.value.formula, err.value.position) == ("3", None)
    with pytest.raises(FormulaError, match=r"allowed names: pi; allowed functions: abs"):
        parse("y", {})  # no symbol: the constants are still allowed


def test_a_formula_of_the_longest_length_is_taken_and_one_more_character_is_refused():
    from adaptcomp.expr import MAX_LENGTH

    assert parse("x1" + " " * (MAX_LENGTH - 2), S) == X[0]
    text = "x1" + " " * (MAX_LENGTH - 1)
    with pytest.raises(FormulaError, match=f"is {MAX_LENGTH + 1} characters long; at most {MAX_LENGTH}") as err:
        parse(text, S)
    assert err.value.position == MAX_LENGTH and err.value.formula == text[:40] + "..."


# Every construct of Python's expression grammar that the whitelist must refuse, with the
# characters the formula alphabet lets through (the others are refused character by character).
REFUSED = {
    "x1 // 2": "this operator is not allowed",  # floor division: must never become a power
    "not x1": "this operator is not allowed",
    "x1 and x2": "BoolOp is not allowed",
    "x1 or x2": "BoolOp is not allowed",
    "x1 if x2 else 0": "IfExp is not allowed",
    "x1 is x2": "Compare is not allowed",
    "x1 in x2": "Compare is not allowed",
    "x1 is not x2": "Compare is not allowed",
    "(x1, x2)": "Tuple is not allowed",
    "()": "Tuple is not allowed",
    "x1.real": "Attribute is not allowed",
    "sin(*x1)": "'*' arguments are not allowed",
    "sin(x1)(x2)": "only a named function may be called",
    "x1 ^ 2": "write '**' for powers",
    "1 .real": "Attribute is not allowed",
    "await x1": "Await is not allowed",
}


@pytest.mark.parametrize("text", list(REFUSED))
def test_every_refused_construct_is_an_error_not_a_formula(text):
    with pytest.raises(FormulaError) as err:
        parse(text, S, what="basis function 4")
    msg = str(err.value)
    assert REFUSED[text] in msg
    assert msg.startswith(f"basis function 4 {text!r}: ") and "allowed names: x1, x2, pi; allowed functions" in msg


@pytest.mark.parametrize(
    "text, expected",
    [
        ("x1 - x2", X[0] - X[1]),
        ("x1 / x2", X[0] / X[1]),
        ("x1 * x2", X[0] * X[1]),
        ("x1 ** x2", X[0] ** X[1]),
        ("x1 + x2", X[0] + X[1]),
        ("-x1", -X[0]),
        ("+x1", X[0]),
        ("2 ** -1", sp.Rational(1, 2)),
    ],
)
def test_each_allowed_operator_builds_its_own_expression(text, expected):
    assert parse(text, S) == expected


def test_the_caret_stands_under_the_position_it_names():
    with pytest.raises(FormulaError) as err:
        parse("  x1 + y", S, what="phi1")
    lines = str(err.value).splitlines()
    assert lines[0] == "phi1 '  x1 + y': unknown name 'y' at position 8"
    assert lines[1] == "      x1 + y" and lines[2] == "           ^"
    assert err.value.position == 7 and err.value.formula == "  x1 + y"
    assert lines[3].startswith("allowed names: x1, x2, pi; allowed functions: abs, acos, asin")


@pytest.mark.parametrize("where", ["start", "middle", "end"])
def test_a_long_formula_shows_a_window_of_60_characters_around_the_error(where):
    """A formula longer than the window: its length instead of its text, an ellipsis where it is cut, and the
    caret under the bad name, wherever it is."""
    from adaptcomp.expr import WINDOW

    terms = ["x1"] * 40
    terms[{"start": 0, "middle": 20, "end": 39}[where]] = "y"
    text = " + ".join(terms)  # 198 characters
    pos = text.index("y")
    with pytest.raises(FormulaError) as err:
        parse(text, S, what="phi1")
    lines = str(err.value).splitlines()
    assert lines[0] == f"phi1 of {len(text)} characters: unknown name 'y' at position {pos + 1}"
    shown, caret = lines[1][4:], lines[2][4:]
    head, tail = shown.startswith("..."), shown.endswith("...")
    assert (head, tail) == {"start": (False, True), "middle": (True, True), "end": (True, False)}[where]
    assert len(shown) == WINDOW + 3 * (head + tail)
    assert shown[len(caret) - 1] == "y" and caret.strip() == "^"
    if where == "middle":  # centred: half the window before the bad name
        assert len(caret) - 1 == 3 + WINDOW // 2
    assert shown.strip(".") in text
    assert err.value.position == pos and err.value.formula == text


def test_a_formula_of_exactly_the_window_is_shown_whole():
    from adaptcomp.expr import WINDOW

    text = "x1 + " * ((WINDOW - 1) // 5) + "y"
    text = " " * (WINDOW - len(text)) + text
    assert len(text) == WINDOW
    with pytest.raises(FormulaError) as err:
        parse(text, S, what="phi1")
    lines = str(err.value).splitlines()
    assert lines[0].startswith(f"phi1 {text!r}: unknown name 'y' at position {WINDOW}")
    assert lines[1] == "    " + text and lines[2] == "    " + " " * (WINDOW - 1) + "^"


@pytest.mark.parametrize("digits, shown", [(20, "1" * 20), (21, "111111...(21 digits)"), (40, "111111...(40 digits)")])
def test_a_huge_exponent_is_shown_whole_up_to_20_digits_then_cut(digits, shown):
    with pytest.raises(FormulaError, match=rf"the exponent {re.escape(shown)} is too large"):
        parse("x1**" + "1" * digits, S)


def test_sgn_is_sign_and_an_unknown_name_gets_a_hint():
    from adaptcomp.errors import FormulaError
    from adaptcomp.expr import parse, state_symbols

    X = {f"x{i + 1}": s for i, s in enumerate(state_symbols(2))}
    assert parse("sgn(x2)", X) == parse("sign(x2)", X)
    with pytest.raises(FormulaError, match=r"'signum' is an unknown function; did you mean 'sign'\?"):
        parse("signum(x2)", X)
    import sympy as sp

    with pytest.raises(FormulaError, match=r"unknown name 'omga'; did you mean 'omega'\?"):
        parse("omga*x1", {**X, "omega": sp.Symbol("c_omega")})
    with pytest.raises(FormulaError, match=r"'erf' is an unknown function at"):  # nothing close: no hint
        parse("erf(x1)", X)


def test_the_nesting_limit_is_100_levels():
    """98 operations, the name and its context: 100 levels of ast's tree of the body; one more is refused."""
    assert parse("-" * 98 + "x1", S) == X[0]
    with pytest.raises(FormulaError, match=r"nested too deeply \(at most 100 levels\) at position 100") as err:
        parse("-" * 99 + "x1", S)
    assert err.value.position == 99  # where it is passed (x1's context, which has no column of its own: x1's)
    with pytest.raises(FormulaError) as err:
        parse("x1 + " + "-" * 98 + "x1", S, what="basis function 3")
    assert err.value.position == 103 and str(err.value).startswith("basis function 3 of 105 characters: nested")
    with pytest.raises(FormulaError, match="nested too deeply at position 201") as err:
        parse("(" * 250 + "x1" + ")" * 250, S)  # Python's own limit on parentheses, 200


@pytest.mark.parametrize("text", ["x1**1000", "x1**-1000", "10**300", "3**600", "0**1000", "1**1000"])
def test_powers_up_to_the_limits_are_accepted(text):
    """|exponent| <= 1000 and a value up to about 1e300: accepted (3**600 is about 1.9e286)."""
    parse(text, S)


@pytest.mark.parametrize(
    "text, reason",
    [
        ("x1**1001", "the exponent 1001 is too large (at most 1000 in magnitude)"),
        ("10**301", "this power is about 10^301, beyond what a double can hold"),
        ("2**1000", "this power is about 10^301, beyond what a double can hold"),
        ("0.5**1000", "this power is about 10^301, beyond what a double can hold"),
    ],
)
def test_powers_beyond_the_limits_are_refused_with_the_reason(text, reason):
    with pytest.raises(FormulaError, match=re.escape(reason)) as err:
        parse(text, S, what="the reference")
    assert str(err.value).startswith(f"the reference {text!r}: ")


@pytest.mark.parametrize("text", ["sqrt(-1)", "x1*log(2) + sqrt(-3)*x2", "log(-1)*x1"])
def test_a_constant_that_is_not_real_is_refused_wherever_it_stands(text):
    """The imaginary unit itself (im = 1), and a complex constant after a real one in the same formula."""
    with pytest.raises(FormulaError, match="is not real"):
        parse(text, S)


@pytest.mark.parametrize("error", [RecursionError, MemoryError])
def test_a_parser_that_runs_out_of_stack_is_a_formula_error(monkeypatch, error):
    """Python 3.11's parser meets its own limits within MAX_LENGTH, so this branch is for a parser that does
    not: its failure is the formula's error, at position 0, not a crash."""
    import ast
    import types

    import adaptcomp.expr as expr

    def parse_fails(*args, **kwargs):
        raise error

    # expr's own view of ast, not the module every importer shares (pytest's assertion rewriting parses too)
    monkeypatch.setattr(expr, "ast", types.SimpleNamespace(**{**vars(ast), "parse": parse_fails}))
    with pytest.raises(
        FormulaError, match=r"basis function 1 'x1\+x2': nested too deeply \(at most 100 levels\)"
    ) as err:
        parse("x1+x2", S, what="basis function 1")
    assert (err.value.formula, err.value.position) == ("x1+x2", 0)


def test_a_decimal_is_read_exactly_as_written():
    """0.30000000000000001 is that decimal, not the double nearest it (whose shortest repr is 0.3)."""
    assert parse("0.30000000000000001", S) == sp.Rational(30000000000000001, 10**17)
    assert parse("0.3", S) == sp.Rational(3, 10) and parse("1e-3", S) == sp.Rational(1, 1000)
    forms = {
        "1.": 1,
        ".5": sp.Rational(1, 2),
        "1e5": 100000,
        "5E+2": 500,
        "1.5e-3": sp.Rational(3, 2000),
        "1_0.5": 10.5,
    }
    assert {text: parse(text, S) for text in forms} == {k: sp.nsimplify(v) for k, v in forms.items()}


def test_a_constant_that_is_not_a_number_is_refused_with_what_is_allowed():
    for text, pos in (("x1 + True", 6), ("None", 1)):
        with pytest.raises(FormulaError) as err:
            parse(text, S, what="basis function 2")
        msg = str(err.value)
        assert (
            msg.startswith(f"basis function 2 {text!r}: the constant") and f"is not a number at position {pos}" in msg
        )
        assert "allowed names: x1, x2, pi" in msg


@pytest.mark.parametrize(
    "text, needle, position",
    [
        ("sin(**x1)", "sin() takes no keyword arguments", 1),  # '=' is refused as a character; '**' is a keyword
        ("sin(*x1)", "'*' arguments are not allowed", 5),
        ("  x1**100000", "the exponent 100000 is too large (at most 1000 in magnitude)", 5),  # after the base
    ],
)
def test_a_refused_call_or_power_names_its_reason_position_and_what_is_allowed(text, needle, position):
    with pytest.raises(FormulaError) as err:
        parse(text, {"x1": X[0]}, what="basis function 1")
    first, _caret, *rest = str(err.value).splitlines()
    assert first == f"basis function 1 {text!r}: {needle} at position {position}"
    assert err.value.position == position - 1
    if "exponent" not in needle:
        assert rest[-1].startswith("allowed names: x1, pi; allowed functions: abs, acos")


@pytest.mark.parametrize("text", ["log(0)", "abs(log(0))", "-abs(log(0))", "log(0) - log(0)"])
def test_a_formula_that_is_infinite_or_nan_is_refused(text):
    """log(0) is complex infinity; its absolute value +infinity, negated -infinity; their difference NaN."""
    with pytest.raises(
        FormulaError, match=re.escape(f"formula {text!r} is undefined (it evaluates to infinity or NaN)")
    ):
        parse(text, {"x1": X[0]})


def test_each_refusal_of_a_value_carries_the_formula_and_shows_it():
    """The FormulaError of a formula that is undefined, too large or not real carries the formula as written
    (its ``formula``) and shows it, with the offending value to 6 digits; 1e300 is the largest number taken."""
    cases = [
        ("log(0)*x1", "formula 'log(0)*x1' is undefined (it evaluates to infinity or NaN)"),
        ("1.0000001e300*x1", "formula '1.0000001e300*x1' holds a number beyond 1e+300, which a double cannot hold"),
        ("sqrt(-2) + x1", "formula 'sqrt(-2) + x1' is not real: sqrt(2)*I = 1.41421*I; formulas must have real values"),
    ]
    for text, msg in cases:
        with pytest.raises(FormulaError) as err:
            parse(text, {"x1": X[0]})
        assert str(err.value) == msg and err.value.formula == text
    assert parse("1e300*x1", {"x1": X[0]}) == sp.Rational(10) ** 300 * X[0]
    edge = int(1e300)  # the double 1e300 written out, 301 digits: the largest number taken, exactly
    assert parse(f"{edge}*x1", {"x1": X[0]}) == edge * X[0]
    with pytest.raises(FormulaError, match="holds a number beyond 1e[+]300"):
        parse(f"{edge + 10**285}*x1", {"x1": X[0]})


def test_each_refused_constant_carries_its_name_and_field():
    from adaptcomp.expr import constant_symbols

    for constants, formula, field, msg in [
        ([("a", 1.0)], "[('a', 1.0)]", "constants", "constants must be a table of named numbers such as {a = 1.0}, "
         "got [('a', 1.0)]"),
        ({"1a": 1.0}, "1a", "constants.1a", "the constant name '1a' is not a valid name (a letter, then letters, "
         "digits or '_')"),
        ({"x1": 1.0}, "x1", "constants.x1", "the constant name 'x1' is reserved (reserved: pi, t, x1 and the "
         "function names)"),
    ]:  # fmt: skip
        with pytest.raises(FormulaError) as err:
            constant_symbols(constants, field="constants", reserved={"x1", "t"})
        assert (str(err.value), err.value.formula, err.value.field) == (msg, formula, field)
