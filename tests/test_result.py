import math

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import InputError
from adaptcomp.kernel.metrics import largest_increase, stays_below_after


@pytest.fixture(scope="module")
def res(case):
    return ac.simulate(
        case["plant"],
        case["control"],
        ac.laws.SpeedGradient(gamma=120),
        case["reference"],
        x0=case["x0"],
        t_end=2,
        dt=1e-3,
    )


def test_named_arrays_have_their_shapes(res):
    N = 2001
    assert res.time.shape == (N,) and res.x.shape == (N, 2) and res.e.shape == (N, 2)
    assert res.theta_hat.shape == (N, 3) and res.u.shape == (N,) and res.V.shape == (N,)
    assert np.allclose(res.e, res.x - res.xd)
    assert np.allclose(res.xd[:, 0], np.cos(res.time))
    assert np.allclose(res.theta_tilde, res.theta_hat - [0.3, 0.1, 0.3])
    # theta_hat(0) = theta_hat0 - psi(0), psi = phi s (math.md); s(0) = 0.05 * (0.5 - 1)
    assert np.allclose(res.theta_hat[0], [0.0, 0.0125, 0.0])


def test_to_pandas_columns(res):
    df = res.to_pandas()
    assert list(df.columns[:7]) == ["t", "x1", "x2", "xd1", "xd2", "e1", "e2"]
    assert {"u", "s", "V", "theta_hat3", "theta_tilde1", "z_int_phi_s1"} <= set(df.columns)
    assert len(df) == 2001 and df["e1"].iloc[-1] == res.e[-1, 0]


@pytest.mark.parametrize("suffix", [".npz", ".csv", ".parquet"])
def test_save_load_roundtrip(res, tmp_path, suffix):
    path = res.save(tmp_path / f"run{suffix}")
    back = ac.Result.load(path)
    for name in ("time", "x", "xd", "e", "u", "theta_hat", "V", "z", "phi", "s", "theta"):
        assert np.array_equal(getattr(back, name), getattr(res, name)), name
    assert back.law == "sg" and back.metrics() == res.metrics()
    if suffix == ".csv":  # a plain table that pandas reads as it is; the metadata beside it
        import json

        import pandas as pd

        df = pd.read_csv(path)
        assert list(df.columns[:3]) == ["t", "x1", "x2"] and len(df) == res.time.size
        assert np.max(np.abs(df["u"].to_numpy() - res.u)) < 1e-12  # exact with float_precision="round_trip"
        assert json.loads(path.with_suffix(".json").read_text())["format"] == "adaptcomp.Result/1"


def test_save_rejects_unknown_suffix(res, tmp_path):
    with pytest.raises(InputError, match="use a .npz, .csv or .parquet path"):
        res.save(tmp_path / "run.mat")


def test_metric_helpers_on_known_data():
    t = np.linspace(0, 4, 5)
    assert stays_below_after(t, np.array([1.0, 0.5, 0.001, 0.2, 0.001]), 0.01) == 4.0
    assert stays_below_after(t, np.array([0.0, 0.0, 0.0, 0.0, 0.0]), 0.01) == 0.0
    assert stays_below_after(t, np.array([0.0, 0.0, 0.0, 0.0, 1.0]), 0.01) == math.inf
    assert largest_increase(np.array([3.0, 1.0, 2.5, 0.5, 1.0])) == 1.5


def test_metrics_numbers(res):
    m = res.metrics(after=1.0, tol=0.05, theta_tol=0.5)
    t, e1 = res.time, res.e[:, 0]
    assert m["iae_e1"] == pytest.approx(np.trapezoid(np.abs(e1), t), rel=1e-12)
    assert m["ise_e2"] == pytest.approx(np.trapezoid(res.e[:, 1] ** 2, t), rel=1e-12)
    assert m["max_abs_e1_after"] == pytest.approx(np.max(np.abs(e1[t >= 1.0])))
    assert m["control_effort"] == pytest.approx(np.trapezoid(res.u**2, t), rel=1e-12)
    assert m["max_abs_u"] == np.max(np.abs(res.u))  # every sample, the first included
    assert m["theta_tilde_final_norm"] == pytest.approx(np.linalg.norm(res.theta_tilde[-1]))
    assert abs(e1[t >= m["settling_time_e1"]]).max() < 0.05
    assert m["V_max_increase"] <= 1e-9 * res.V[0]
    with pytest.raises(InputError, match="tol must be > 0"):
        res.metrics(tol=0)


# -- each accumulator on known data: the NumPy reduction and the kernel's on-the-fly code ------------

from adaptcomp.kernel.metrics import OPTIONS, Final, Initial, Integral, LargestRise, MaxAbs, StaysBelow  # noqa: E402


def on_the_fly(acc, t, s, opts):
    """Run an accumulator's numba lines as plain Python over (t, s), as the batched kernel does per step."""
    raw = [0.0] * acc.slots
    o = [opts[k] for k in OPTIONS]
    env = {"math": math, "raw": raw, "opts": o}
    for i in range(t.size):
        env.update(
            s=float(s[i]),
            t=float(t[i]),
            late=bool(t[i] >= opts["after"] - 1e-12),
            h=float(t[i] - t[i - 1]) if i else 0.0,
        )
        exec("\n".join(acc.start_code(0) if i == 0 else acc.step_code(0)) or "pass", env)
    return float(acc.finish(np.array([raw]), opts)[0])


T5 = np.arange(5.0)
CASES = [  # accumulator, signal over t = 0..4 (or 0..3), options, the exact value
    (Integral(), np.array([1.0, 3.0, 0.0, 0.0]), {}, 3.5),  # trapezoid: left rectangles give 4
    (Integral(square=True), np.array([1.0, 3.0, 0.0, 0.0]), {}, 9.5),
    (Integral(), np.array([-1.0, 1.0, -1.0, 1.0]), {}, 3.0),
    (MaxAbs(after=True), np.array([9.0, 7.0, 5.0, -1.0, 2.0]), {"after": 2.0}, 5.0),  # t = after counts, t < after not
    (MaxAbs(after=True), np.array([9.0, 7.0, 5.0, -1.0, 2.0]), {"after": 4.5}, math.nan),
    (MaxAbs(), np.array([1.0, -9.0, 5.0, -1.0, 2.0]), {"after": 2.0}, 9.0),
    (MaxAbs(after=True), np.array([1.0, 2.0, 0.0, 0.0, 0.0]), {"after": 2.0}, 0.0),  # 0 after: 0, not "none"
    (StaysBelow("tol"), np.array([1.0, 0.1, 0.7, 0.2, 0.1]), {"tol": 0.5}, 3.0),
    (StaysBelow("tol"), np.array([0.1, 0.1, 0.2, 0.2, 0.1]), {"tol": 0.5}, 0.0),
    (StaysBelow("tol"), np.array([0.1, 0.1, 0.2, 0.2, 0.5]), {"tol": 0.5}, math.inf),  # |s| < tol is strict
    (StaysBelow("theta_tol"), np.array([1.0, -0.6, 0.0, 0.0, 0.0]), {"theta_tol": 0.5}, 2.0),
    (Final(), np.array([1.0, 2.0, 3.0, 4.0, 5.0]), {}, 5.0),
    (Initial(), np.array([1.0, 2.0, 3.0, 4.0, 5.0]), {}, 1.0),
    (LargestRise(), np.array([3.0, 1.0, 2.5, 0.5, 1.0]), {}, 1.5),
    (LargestRise(), np.array([3.0, 2.0, 1.0, 0.5, 0.0]), {}, 0.0),
]


@pytest.mark.parametrize(
    "acc, s, given, expected", CASES, ids=[f"{type(c[0]).__name__}-{i}" for i, c in enumerate(CASES)]
)
def test_each_accumulator_on_known_data_both_ways(acc, s, given, expected):
    t = T5[: s.size]
    opts = {**{k: o.default for k, o in OPTIONS.items()}, "after": 0.0, **given}
    for value in (acc.series(t, s, opts), on_the_fly(acc, t, s, opts)):
        assert value == expected or (math.isnan(expected) and math.isnan(value)), (value, expected)


def test_window_cuts_every_array_and_keeps_the_rest(res):
    w = res.window(0.5, 1.0)
    assert w.time[0] == pytest.approx(0.5) and w.time[-1] == pytest.approx(1.0) and w.time.size == 501
    for name in ("x", "z", "xd", "e", "s", "phi", "theta_hat", "u", "V"):
        assert np.array_equal(getattr(w, name), getattr(res, name)[500:1001]), name
    assert w.label == res.label and np.array_equal(w.theta, res.theta)


def test_the_default_after_is_the_middle_of_the_recorded_span():
    t = np.array([0.0, 2.0, 2.75, 3.0, 4.0, 6.0])  # not evenly spaced: the middle is 3, not a sample's index
    e1 = np.array([0.0, 9.0, 8.0, 5.0, 1.0, 0.0])
    z = np.zeros((6, 0))
    res = ac.Result(
        time=t,
        x=np.column_stack([e1, e1]),
        z=z,
        xd=np.zeros((6, 2)),
        e=np.column_stack([e1, e1]),
        s=e1,
        phi=np.ones((6, 1)),
        theta_hat=np.ones((6, 1)),
        u=e1,
        V=None,
        theta=np.array([1.0]),
    )
    m = res.metrics()
    assert m["after"] == 3.0 and m["max_abs_e1_after"] == 5.0
    assert math.isnan(m["V_max_increase"]) and math.isnan(m["V_max_increase_rel"])
    assert largest_increase(np.array([2.0])) == 0.0 and math.isnan(largest_increase(np.array([])))


def synthetic(t, e1, V=None):
    n = t.size
    e = np.column_stack([e1, e1])
    return ac.Result(
        time=t,
        x=e,
        z=np.zeros((n, 0)),
        xd=np.zeros((n, 2)),
        e=e,
        s=e1,
        phi=np.ones((n, 1)),
        theta_hat=np.ones((n, 1)),
        u=e1,
        V=V,
        theta=np.array([1.0]),
    )


def test_option_defaults_and_the_middle_of_a_span_that_does_not_start_at_zero():
    res = synthetic(np.array([1.0, 2.0, 3.0, 3.5, 4.0, 6.0]), np.array([0.0, 9.0, 8.0, 5.0, 1.0, 0.0]))
    m = res.metrics()
    assert (m["after"], m["tol"], m["theta_tol"]) == (3.5, 0.01, 0.01)  # 1 + (6 - 1) / 2
    assert m["max_abs_e1_after"] == 5.0
    # the window from after to the end, the tail the last 10 % of the span: 6 - 0.1 (6 - 1)
    assert (m["window_start"], m["window_end"], m["tail_start"]) == (3.5, 6.0, 5.5)


def test_the_relative_V_rise_is_over_V0_and_undefined_when_V0_is_zero():
    t = np.arange(5.0)
    m = synthetic(t, np.zeros(5), V=np.array([0.5, 0.25, 0.45, 0.1, 0.0])).metrics()
    assert m["V_max_increase"] == pytest.approx(0.2) and m["V_max_increase_rel"] == pytest.approx(0.4)
    m = synthetic(t, np.zeros(5), V=np.array([0.0, 0.0, 0.3, 0.1, 0.0])).metrics()
    assert m["V_max_increase"] == pytest.approx(0.3) and math.isnan(m["V_max_increase_rel"])


def test_the_relative_convergence_time_is_the_time_after_which_the_relative_error_stays_below_tol(case):
    import adaptcomp as ac

    res = ac.simulate(case["plant"], case["control"], ac.laws.SpeedGradient(), case["reference"], x0=case["x0"],
                      t_end=30.0)  # fmt: skip
    m = res.metrics(theta_rtol=0.1)
    for i, theta in enumerate(case["plant"].theta):
        rel = np.abs(res.theta_tilde[:, i]) / abs(theta)
        t = m[f"theta_conv_time_rel{i + 1}"]
        k = int(np.searchsorted(res.time, t))
        assert np.all(rel[k:] < 0.1) and rel[k - 1] >= 0.1  # below for good from t on, not just before
    assert m["theta_conv_time_rel"] == max(m[f"theta_conv_time_rel{i}"] for i in (1, 2, 3)) < 30
    assert m["theta_conv_time"] > m["theta_conv_time_rel"]  # 0.01 absolute is stricter than 10 % here


def test_without_pyarrow_csv_still_works_and_parquet_says_which_extra(res, tmp_path, monkeypatch):
    import sys

    for name in ("pyarrow", "pyarrow.csv", "pyarrow.parquet"):
        monkeypatch.setitem(sys.modules, name, None)  # as if it were not installed
    path = res.save(tmp_path / "run.csv")  # pandas writes the same plain table
    back = ac.Result.load(path)
    assert np.array_equal(back.x, res.x) and np.array_equal(back.u, res.u)
    with pytest.raises(InputError, match=r"needs pyarrow, an optional dependency: pip install 'adaptcomp\[arrow\]'"):
        res.save(tmp_path / "run.parquet")
    from adaptcomp.cli import main

    assert main(["run", "coulomb-servo", "--out", str(tmp_path / "o"), "--formats", "parquet"]) == 2
    assert not (tmp_path / "o").exists()


def test_the_result_files_know_every_array_of_a_result():
    """result_files names the arrays a file holds; they are the Result's array fields (theta aside)."""
    import dataclasses

    from adaptcomp.files.result_files import _ARRAYS

    fields = [f.name for f in dataclasses.fields(ac.Result) if f.type in ("np.ndarray", "np.ndarray | None")]
    fields.remove("theta")
    assert list(_ARRAYS) == fields
