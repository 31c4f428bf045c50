"""The compiled engine against an independent plain-NumPy RK4 of the case study."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import adaptcomp as ac
from _helpers import numpy_rk4
from adaptcomp.errors import DivergenceError
from adaptcomp.kernel.integrators import METHODS

P = np.array([[1.35, 0.05], [0.05, 0.11]])
K = np.array([10.0, 5.0])
THETA = np.array([0.3, 0.1, 0.3])


def case_rhs(law, gamma):
    """The case study's closed loop written out by hand (docs/math.md), y = [x1, x2, z1..z3]."""
    G = gamma * np.eye(3) if np.ndim(gamma) == 0 else np.asarray(gamma, dtype=float)

    def signals(t, y):
        x, z = y[:2], y[2:]
        xd = np.array([np.cos(t), -np.sin(t)])
        e = x - xd
        s = P[1] @ e
        phi = np.array([np.sign(x[1]), x[0], x[1]])
        if law == "none":
            th = np.zeros(3)
        elif law == "sg":
            th = -phi * s - G @ z
        elif law == "gradient":
            th = z
        else:  # huang, q = 1
            th = z - np.array([abs(x[1]), x[0] * x[1], x[1] ** 2 / 2])
        u = -np.cos(t) - K @ e + th @ phi
        return x, e, s, phi, th, u

    def f(t, y):
        x, e, s, phi, th, u = signals(t, y)
        dx = [x[1], u - THETA @ phi]
        if law == "none":
            dz = []
        elif law == "sg":
            dz = phi * s
        elif law == "gradient":
            dz = -G @ phi * s
        else:
            dz = phi * (u - th @ phi) + np.array([0.0, x[1] ** 2, 0.0]) - s * phi
        return np.concatenate([dx, dz])

    return f, signals


GM = [[12.0, 3.0, 0.0], [3.0, 8.0, 1.0], [0.0, 1.0, 5.0]]  # a full SPD Gamma
LAWS = {
    "none": lambda: ac.laws.NoCompensation(),
    "sg": lambda: ac.laws.SpeedGradient(gamma=120),
    "gradient": lambda: ac.laws.Gradient(gamma=10),
    "huang": lambda: ac.laws.Huang(q="1"),
    "gradient-matrix": lambda: ac.laws.Gradient(gamma=GM),
    "sg-matrix": lambda: ac.laws.SpeedGradient(gamma=GM),
}


@pytest.mark.parametrize("name", list(LAWS))
def test_compiled_engine_matches_numpy_rk4(name, case):
    dt, t_end = 1e-3, 3.0
    nsteps = int(round(t_end / dt))
    res = ac.simulate(
        case["plant"], case["control"], LAWS[name](), case["reference"], x0=case["x0"], t_end=t_end, dt=dt
    )
    gamma = GM if name.endswith("-matrix") else (120.0 if name == "sg" else 10.0)
    name = name.removesuffix("-matrix")
    f, signals = case_rhs(name, gamma)
    x0 = np.array(case["x0"])
    z0 = {"none": [], "sg": [0, 0, 0], "gradient": [0, 0, 0], "huang": [0.0, 0.0, 0.0]}[name]
    if name == "huang":  # z(0) = theta_hat0 + g(x(0))
        z0 = [abs(x0[1]), x0[0] * x0[1], x0[1] ** 2 / 2]
    Y = numpy_rk4(f, np.concatenate([x0, z0]), dt, nsteps)
    assert res.x.shape == (nsteps + 1, 2)
    assert np.max(np.abs(res.x - Y[:, :2])) < 1e-9
    if name != "none":
        assert np.max(np.abs(res.z - Y[:, 2:])) < 1e-9
    th = np.array([signals(t, y)[4] for t, y in zip(res.time, Y)])
    u = np.array([signals(t, y)[5] for t, y in zip(res.time, Y)])
    assert np.max(np.abs(res.theta_hat - th)) < 1e-9
    assert np.max(np.abs(res.u - u)) < 1e-9
    # V as docs/math.md writes it, from the reference's own signals
    G = np.eye(3) * gamma if np.ndim(gamma) == 0 else np.asarray(gamma)
    tt = th - THETA
    ePe = np.einsum("ni,ij,nj->n", res.e, P, res.e)
    s = res.e @ P[1]
    V = {"none": None, "gradient": ePe + np.einsum("ni,ij,nj->n", tt, np.linalg.inv(G), tt),
         "sg": ePe / 2 + np.einsum("ni,ij,nj->n", tt + res.phi * s[:, None], np.linalg.inv(G),
                                   tt + res.phi * s[:, None]) / 2,
         "huang": ePe + np.sum(tt**2, axis=1)}[name]  # fmt: skip
    if V is None:
        assert res.V is None
    else:
        assert np.max(np.abs(res.V - V)) < 1e-9


@pytest.fixture(scope="module")
def smooth_reference():
    """A smooth loop (no sign in phi) and its solution at t = 2 from its generated rhs, by scipy at rtol 1e-12."""
    from adaptcomp.kernel.engine import kernel
    from adaptcomp.kernel.loop import assemble_with_values

    plant = ac.Plant(order=2, basis=["x1", "x2", "sin(x1)"], theta=[0.1, 0.3, 0.5])
    parts = (plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=20), ac.Reference("cos(t)"))
    loop, values = assemble_with_values(*parts)
    k = kernel(loop)
    p = loop.pack(values)
    y0 = np.empty(loop.n_y)
    rb = np.empty(len(loop.ref_assignments))
    k.module.refs(0.0, p, rb)
    k.module.init(0.0, np.array([0.5, 0.0]), p, rb, y0)

    def f(t, y):
        dy = np.empty_like(y)
        k.module.refs(t, p, rb)
        k.module.rhs(t, y, p, rb, dy)
        return dy

    return parts, solve_ivp(f, (0, 2.0), y0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_has_its_order_on_a_smooth_loop(method, smooth_reference):
    """Halving dt divides the error by about 2^order (diffrax's test_ode_order, over every tableau)."""
    parts, exact = smooth_reference
    errs = []
    for dt in (0.02, 0.01, 0.005):
        res = ac.simulate(*parts, x0=[0.5, 0.0], t_end=2.0, dt=dt, method=method)
        errs.append(np.max(np.abs(np.concatenate([res.x[-1], res.z[-1]]) - exact)))
    orders = [np.log2(errs[0] / errs[1]), np.log2(errs[1] / errs[2])]
    assert all(abs(o - METHODS[method].order) < 0.4 for o in orders), (errs, orders)


def test_record_every_keeps_every_mth_step_and_the_last(case):
    args = (case["plant"], case["control"], ac.laws.SpeedGradient(gamma=120), case["reference"])
    full = ac.simulate(*args, x0=case["x0"], t_end=1.0, dt=1e-3)
    thin = ac.simulate(*args, x0=case["x0"], t_end=1.0, dt=1e-3, record_every=300)
    assert thin.time.tolist() == pytest.approx([0.0, 0.3, 0.6, 0.9, 1.0])
    idx = [0, 300, 600, 900, 1000]
    assert np.array_equal(thin.x, full.x[idx]) and np.array_equal(thin.theta_hat, full.theta_hat[idx])


def test_divergence_says_when_and_where_and_keeps_the_result():
    # u - theta^T phi with theta far above what the law can follow: x1' = x1 + x1**3 blows up
    plant = ac.Plant(order=1, basis=["x1**3"], theta=[-5.0])
    control = ac.LinearizingControl(gains=[0.5])
    with pytest.raises(DivergenceError) as err:
        ac.simulate(plant, control, ac.laws.NoCompensation(), ac.Reference("0"), x0=[2.0], t_end=5, dt=1e-3, bound=1e3)
    exc = err.value
    assert exc.signal == "x1"
    assert 0 < exc.time < 5
    assert f"diverged at t = {exc.time:.6g}" in str(exc) and "the state x1 left the bound" in str(exc)
    res = exc.result
    assert res.status == "diverged" and res.time[-1] < exc.time
    assert np.all(np.isfinite(res.x)) and np.all(np.abs(res.x) <= 1e3)
    # the same, returned instead of raised
    res2 = ac.simulate(
        plant,
        control,
        ac.laws.NoCompensation(),
        ac.Reference("0"),
        x0=[2.0],
        t_end=5,
        dt=1e-3,
        bound=1e3,
        on_divergence="return",
    )
    assert res2.status == "diverged" and np.array_equal(res2.x, res.x)


def test_nan_in_a_signal_is_reported():
    plant = ac.Plant(order=1, basis=["sqrt(x1)"], theta=[1.0])  # x1 goes negative: sqrt is NaN
    with pytest.raises(DivergenceError, match="became NaN") as err:
        ac.simulate(
            plant,
            ac.LinearizingControl(gains=[2.0]),
            ac.laws.NoCompensation(),
            ac.Reference("-1"),
            x0=[1.0],
            t_end=5,
            dt=1e-3,
        )
    assert err.value.signal in ("x1", "phi1", "u")


def test_a_new_process_loads_the_kernel_from_disk(tmp_path):
    """Same structure, other numbers, new process: numba finds the machine code in the cache (the C
    backend's cache: tests/test_cbackend.py)."""
    script = textwrap.dedent("""
        import json, sys, time
        import adaptcomp as ac
        theta = float(sys.argv[1])
        plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[theta, 0.1, 0.3])
        res = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120),
                          ac.Reference("cos(t)"), x0=[0.5, 0], t_end=1, dt=1e-3)
        from adaptcomp.kernel._memo import STRUCTURES
        (entry,) = STRUCTURES.values()
        (k,) = entry.kernels.values()
        print(json.dumps({"hits": sum(k.module.run.stats.cache_hits.values()),
                          "misses": sum(k.module.run.stats.cache_misses.values()),
                          "x": res.x[-1].tolist(), "digest": k.digest}))
    """)
    env = {**os.environ, "ADAPTCOMP_CACHE_DIR": str(tmp_path), "ADAPTCOMP_BACKEND": "numba"}
    runs = [
        json.loads(
            subprocess.run([sys.executable, "-c", script, th], env=env, capture_output=True, text=True, check=True)
            .stdout.strip()
            .splitlines()[-1]
        )
        for th in ("0.3", "0.9")
    ]
    assert runs[0]["misses"] == 1 and runs[0]["hits"] == 0  # compiled in the first process
    assert runs[1]["misses"] == 0 and runs[1]["hits"] == 1  # loaded from disk in the second
    assert runs[0]["digest"] == runs[1]["digest"]
    assert runs[0]["x"] != runs[1]["x"]
    assert len(list(tmp_path.glob("kernel_*.py"))) == 1


def test_a_butcher_tableau_is_checked_when_it_is_made():
    from fractions import Fraction as F

    from adaptcomp.errors import ContractError
    from adaptcomp.kernel.integrators import ButcherTableau

    h, t = F(1, 2), F(1, 3)
    valid = [  # consistent, and each with stages the checks must not mistake: c = 0 again, c = 1 twice
        ButcherTableau("midpoint", 2, c=(0, h), a=((h,),), b=(0, 1)),
        ButcherTableau("zero-stage", 1, c=(0, 0, 1), a=((0,), (0, 1)), b=(t, t, t)),
        ButcherTableau("back-to-zero", 1, c=(0, h, 0), a=((h,), (0, 0)), b=(t, t, t)),
        ButcherTableau("twice-one", 1, c=(0, 1, 1), a=((1,), (h, h)), b=(t, t, t)),
    ]
    assert [tab.stages for tab in valid] == [2, 3, 3, 3]
    where = "the Butcher tableau of 'bad': "
    bad = {
        "c needs 2 entries and a needs rows of 1..1 entries": dict(c=(0,), a=((h,),), b=(0, 1)),
        "c needs 3 entries and a needs rows of 1..2 entries": dict(c=(0, h, 1), a=((h,),), b=(0, 0, 1)),
        "an explicit method starts with c_1 = 0, got 1/2": dict(c=(h, t), a=((t,),), b=(0, 1)),
        "row 2 of a sums to 0.25, not c_2 = 1/2": dict(c=(0, h), a=((F(1, 4),),), b=(0, 1)),
        "row 3 of a sums to 0.5, not c_3 = 1": dict(c=(0, h, 1), a=((h,), (0, h)), b=(0, 0, 1)),
        "the weights b sum to 0.5, not 1": dict(c=(0, h), a=((h,),), b=(0, h)),
        "a stage at c = 0 after one at c = 1 is not supported": dict(c=(0, 1, 0), a=((1,), (1, -1)), b=(t, t, t)),
    }
    for message, kw in bad.items():
        with pytest.raises(ContractError) as err:
            ButcherTableau("bad", 2, **kw)
        assert str(err.value) == where + message
    for name, tab in METHODS.items():  # the shipped ones: consistent, and of the order they claim (see above)
        assert tab.name == name and abs(float(sum(tab.b)) - 1) < 1e-15


def test_a_run_in_segments_for_progress_is_the_same_to_the_bit(case, monkeypatch):
    """A long run reports progress by running in segments; the arithmetic is that of one piece."""
    import adaptcomp.kernel.engine as engine

    args = dict(plant=case["plant"], control=case["control"], law=ac.laws.SpeedGradient(), reference=case["reference"],
                x0=case["x0"], t_end=10.0, record_every=7)  # fmt: skip
    whole = ac.simulate(**args)
    monkeypatch.setattr(engine, "SEGMENT", 999)
    done = []
    pieces = ac.simulate(**args, progress=done.append)
    assert done == sorted(done) and done[-1] == 10_000 and len(done) == 11
    for name in ("time", "x", "z", "theta_hat", "u", "V"):
        assert np.array_equal(getattr(whole, name), getattr(pieces, name)), name
    # a divergence inside a later segment stops there, as in one piece
    monkeypatch.setattr(engine, "SEGMENT", 300)
    args.update(bound=0.6)  # x2 leaves it at step 925, in the fourth segment
    a, b = (
        ac.simulate(**args, on_divergence="return"),
        ac.simulate(**args, on_divergence="return", progress=lambda d: None),
    )
    assert a.status == b.status == "diverged" and "step 925 of 10000" in a.message
    assert a.message == b.message and np.array_equal(a.x, b.x)
