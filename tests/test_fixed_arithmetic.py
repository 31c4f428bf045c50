"""The fixed-point printer's pieces (deploy/cfixed.py): its trees, their evaluation, the formats and the C helpers.

- every expression kind the controller's program uses becomes a tree that evaluates to sympy's own value;
- a fraction length is the longest that holds margin x peak in an int32, a constant's the longest that holds it;
- the C helpers round half away from zero, shift only non-negative values, and saturate at +-(2^31 - 1),
  counting each saturation.
"""

import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

from adaptcomp.deploy.cfixed import INT_MAX, Evaluator, const_frac, frac_for, helpers, parse_format, to_ir
from adaptcomp.errors import InputError, NotApplicable
from adaptcomp.kernel.program import Clip

x, y, z = sp.symbols("x y z", real=True)
EXPRS = [
    x * y / z + 2,
    -x + 3 * y**2 - z**3 / 4,
    sp.sign(x) * sp.Abs(y),
    sp.Max(x, y, z) - sp.Min(x, 0.5),
    Clip(x, -0.25, y),
    sp.Heaviside(x) + sp.Heaviside(y, 0.25),
    sp.Piecewise((x, sp.And(x > 0, y <= 0.1)), (y, sp.Or(sp.Eq(z, 1), sp.Ne(x, y))), (z, True)),
    sp.Piecewise((1 / x, sp.Not(x < 0.5)), (0, True)),
    x * y**-2,
]


@pytest.mark.parametrize("expr", EXPRS, ids=[sp.sstr(e)[:40] for e in EXPRS])
def test_every_kind_of_expression_evaluates_to_sympy_s_value(expr):
    rng = np.random.default_rng(7)
    vals = {"x": rng.uniform(-2, 2, 200), "y": rng.uniform(-2, 2, 200), "z": rng.choice([1.0, 2.5, -0.5], 200)}
    vals["x"][:5] = [0.0, 0.5, 1.0, -0.25, 2.0]
    got = Evaluator().run(to_ir(expr, "test"), vals, "test")
    f = sp.lambdify((x, y, z), expr, modules=[{"Heaviside": lambda a, h=0.5: np.heaviside(a, h),
                                               "Clip": lambda a, lo, hi: np.minimum(np.maximum(a, lo), hi)},
                                              "numpy"])  # fmt: skip
    with np.errstate(all="ignore"):
        want = np.broadcast_to(f(vals["x"], vals["y"], vals["z"]), (200,))
    assert np.allclose(got, want, rtol=1e-14, atol=1e-14, equal_nan=True)


def test_a_function_without_an_integer_form_is_refused_naming_it_and_the_signal():
    for expr, name in ((sp.exp(x), "exp"), (sp.sqrt(x), "sqrt"), (sp.tanh(x) + 1, "tanh"), (sp.sin(y), "sin")):
        with pytest.raises(NotApplicable, match="no libm") as err:
            to_ir(expr, "u of ctrl")
        assert err.value.field == "fixed" and name in str(err.value) and "in u of ctrl" in str(err.value)


def test_the_evaluator_keeps_each_node_s_largest_magnitude_and_the_signal_it_is_in():
    ev = Evaluator()
    node = to_ir(x * 3 - y, "s")
    ev.run(node, {"x": np.array([1.0, -2.0]), "y": np.array([0.5, 4.0])}, "s (ctrl)")
    assert ev.peak[node] == 10.0 and ev.owner[node] == "s (ctrl)"
    assert ev.peak[("mul", ("sym", "x"), ("const", 3.0))] == 6.0


@pytest.mark.parametrize("peak", [1e-9, 3e-4, 0.5, 1.0, 1.7, 1000.0, 2.5e8])
def test_a_fraction_length_is_the_longest_that_holds_its_margin(peak):
    f = frac_for(peak, 4.0)
    assert 4.0 * peak * 2.0**f <= INT_MAX < 4.0 * peak * 2.0 ** (f + 1)
    c = const_frac(peak)
    assert peak * 2.0**c <= INT_MAX < peak * 2.0 ** (c + 1)
    assert frac_for(0.0, 4.0) == frac_for(1.0, 4.0) and const_frac(0.0) == 30


def test_a_format_is_int32_or_q_m_f_with_m_plus_f_31():
    assert parse_format("int32").frac is None and parse_format("q15.16").frac == 16
    assert parse_format("q0.31").frac == 31 and parse_format("q31.0").integer_bits == 31
    for bad in ("q16.16", "q15.15", "int16", "q-1.32", "", None, 16.16):
        with pytest.raises(InputError) as err:
            parse_format(bad)
        assert err.value.field == "fixed"


C_TEST = r"""
#include <stdint.h>
#include <stdio.h>
@HELPERS@
int main(void)
{
    uint32_t ns = 0;
    /* value * 2^-s rounded half away from zero */
    printf("%d %d %d %d %d %d\n", fc_q(5, 1, &ns), fc_q(-5, 1, &ns), fc_q(6, 2, &ns), fc_q(-6, 2, &ns),
           fc_q(7, 2, &ns), fc_q(-7, 2, &ns));
    printf("%u\n", ns);
    {  /* the arguments of a call are evaluated in no defined order: ns read after both */
        const int32_t a = fc_q(INT64_C(1) << 40, 0, &ns), b = fc_q(-(INT64_C(1) << 40), 0, &ns);
        printf("%d %d %u\n", a, b, ns);
    }
    {
        const int32_t a = fc_q(3, -4, &ns), b = fc_q(1 << 28, -4, &ns);
        printf("%d %d %u\n", a, b, ns);
    }
    printf("%d %d %d\n", fc_div(1, 3, 3, &ns), fc_div(-7, 2, 0, &ns), fc_div(0, 0, 0, &ns));
    printf("%d %lld\n", fc_abs(-INT32_MAX), (long long)fc_shr(-3, 1));
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine: the C is not built")
def test_the_c_helpers_round_half_away_from_zero_and_saturate_counting(tmp_path):
    text = C_TEST.replace("@HELPERS@", helpers("fc_div( fc_abs( fc_shr( fc_neg("))
    (tmp_path / "t.c").write_text(text)
    exe = tmp_path / "t"
    strict = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wno-unused-function"]
    subprocess.run(["cc", *strict, "-o", str(exe), str(tmp_path / "t.c")], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0].split() == ["3", "-3", "2", "-2", "2", "-2"]  # 2.5 -> 3, -2.5 -> -3, 1.5 -> 2, 1.75 -> 2
    assert out[1] == "0"
    assert out[2].split() == [str(INT_MAX), str(-INT_MAX), "2"]
    assert out[3].split() == ["48", str(INT_MAX), "3"]  # 3 * 16; 2^28 * 16 saturates
    assert out[4].split() == ["2", "-3", "0"]  # 1/3 * 8 = 2.67 -> 2 (toward zero); -7/2 -> -3
    assert out[5].split() == [str(INT_MAX), "-2"]


def test_a_branch_never_taken_in_the_run_keeps_the_range_of_all_its_values():
    """The adaptation gate's seat is taken only at a resume, which the scenario's run never has: its format comes
    from its values at the run's estimates, not from no sample at all (which would give it 28 fraction bits)."""
    f, h, z = sp.symbols("f h z", real=True)
    expr = sp.Piecewise((h + 10, sp.Eq(f, 0)), (z, True))
    ev = Evaluator()
    node = to_ir(expr, "seat")
    ev.run(node, {"f": np.ones(4), "h": np.full(4, 20.0), "z": np.full(4, 1.0)}, "seat")
    seat = to_ir(h + 10, "seat")
    assert ev.peak[seat] == 30.0 and ev.peak[node] == 1.0
    ev.run(node, {"f": np.array([1.0, 0.0]), "h": np.array([50.0, 2.0]), "z": np.array([1.0, 1.0])}, "seat")
    assert ev.peak[seat] == 30.0  # taken at the second sample only: its peak there (12), below the first call's
