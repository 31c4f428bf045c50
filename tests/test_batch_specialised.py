"""A batch kernel specialised to the metrics asked (issue 14, part 2).

``run_batch(..., metrics=[...])`` (and every sweep, with its ``metrics``) runs a kernel that accumulates
only those metrics and computes only the signals they read.  What it keeps is the full kernel's numbers,
bit for bit: the same common subexpressions, less the assignments nothing kept reads.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import InputError
from adaptcomp.kernel import cbackend, engine
from adaptcomp.kernel.batch import run_batch
from adaptcomp.kernel.loop import assemble_with_values
from adaptcomp.kernel.metrics import layout, metric_names
from adaptcomp.parts.realism import Realism
from adaptcomp.simulate import realism_kwargs, settings_for
from adaptcomp.sweep.plan import DEFAULT_METRICS

CASE = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")


def _loop(kind):
    plant, law, realism = ac.Plant(2, CASE, THETA), ac.laws.SpeedGradient(gamma=120), Realism()
    if kind == "leakage":
        law = ac.laws.SpeedGradient(gamma=120, sigma=0.05)  # its extra rate terms are printed apart
    elif kind == "sampled":
        plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1))
        law = ac.laws.SpeedGradient(gamma=120, sigma=0.01, projection=([-1, -1, -1], [1, 1, 1]))
        realism = Realism(model=ac.Model(CASE, THETA), controller=ac.Sampled(ts=2e-3, substeps=4, delay=True),
                          sensors=ac.Sensors(noise=[1e-3, 0.0], seed=1, velocity="difference"),
                          actuator=ac.Actuator(u_max=5.0, rate_max=400.0))  # fmt: skip
    loop, values = assemble_with_values(plant, GAINS, law, COS, realism)
    sim = settings_for(realism, t_end=2.0, dt=2e-3 if kind == "sampled" else 1e-3)
    rng = np.random.default_rng(3)
    params = np.tile(loop.pack(values), (16, 1))
    params[:, :3] *= rng.uniform(0.5, 1.5, (16, 3))
    X0 = rng.uniform(-1, 1, (16, loop.n))
    return loop, X0, params, sim


@pytest.mark.parametrize("kind", ["continuous", "leakage", "sampled"])
def test_a_specialised_batch_gives_the_full_batchs_numbers_bit_for_bit(kind):
    loop, X0, params, sim = _loop(kind)
    full = run_batch(loop, X0, params, sim=sim, options={"after": 1.0})
    assert (full.status[:, 0] == 0).all()
    for keep in (DEFAULT_METRICS, ["iae_e1"], ["V_max_increase_rel", "theta_hat_slope2"], ["max_abs_u_tail"]):
        out = run_batch(loop, X0, params, sim=sim, options={"after": 1.0}, metrics=keep)
        assert sorted(out.metrics) == sorted(keep)
        assert np.array_equal(out.status, full.status)
        for name in keep:
            assert np.array_equal(out.metrics[name], full.metrics[name], equal_nan=True), (kind, name)
    kept = [o for o in engine.entry(loop).kernels if isinstance(o, tuple) and o[1].metrics]
    assert {o[1].metrics for o in kept} >= {("iae_e1",), ("max_abs_u_tail",)}  # specialised kernels ran


def test_the_specialised_kernel_computes_only_what_its_metrics_read():
    loop, *_ = _loop("continuous")
    col = {name: i for i, name in enumerate(loop.output_names)}
    opts = replace(engine.default_options(), metrics=("iae_e1",))
    blocks = engine.blocks_of(loop, "rk4", opts)
    rhs_out = blocks["loop"].split("def rhs_out")[1].split("def init")[0]
    written = sorted(int(line.split("[")[1].split("]")[0]) for line in rhs_out.splitlines() if line.strip()[:2] == "o[")
    assert written == [col["e1"]]  # not u, theta_hat, nor V's quadratic form
    assert "p_law_Gamma_inv_0" not in rhs_out.split("p[20]")[1]  # V's terms are gone, not merely unstored
    full = engine.blocks_of(loop, "rk4")
    assert full["loop"].split("def rhs_out")[1].count("    o[") == len(loop.outputs)
    # one Integral's two slots (the integral, the last |e1|) instead of the 35 metrics' dozens
    slots = lambda text: set(re.findall(r"raw\[(\d+)\]", text))
    assert slots(blocks["metrics"]) == {"0", "1"} and len(slots(full["metrics"])) > 50
    # the state derivatives are those of the full kernel, line for line
    dy = lambda text: [ln for ln in text.split("def rhs_out")[1].split("def init")[0].splitlines() if "dy[" in ln]
    assert dy(blocks["loop"]) == dy(full["loop"])
    assert "specialised to the metrics: iae_e1" in engine.source_of(loop, "rk4", opts)


def test_the_layout_of_some_metrics_holds_what_they_are_finished_from():
    lay = layout(2, 3, True, frozenset(["theta_tilde_final_norm", "V_max_increase_rel", "iae_e2"]))
    assert [i.name for i in lay.instances] == ["iae_e2", "theta_tilde_final1", "theta_tilde_final2",
                                               "theta_tilde_final3", "V_max_increase", "V_initial"]  # fmt: skip
    assert [i.slot for i in lay.instances] == [0, 2, 3, 4, 5, 7] and lay.n_raw == 8  # an Integral takes 2
    assert lay.names == ["iae_e2", "theta_tilde_final_norm", "V_max_increase_rel"]
    assert [d[0] for d in lay.derived] == ["theta_tilde_final_norm", "V_max_increase_rel"]
    assert layout(2, 3, True).names == metric_names(2, 3)


def test_a_trace_runs_the_full_kernel_and_returns_the_metrics_asked():
    loop, X0, params, sim = _loop("continuous")
    full = run_batch(loop, X0, params, sim=sim, options={"after": 1.0}, trace_every=100)
    out = run_batch(loop, X0, params, sim=sim, options={"after": 1.0}, trace_every=100, metrics=["rms_e2"])
    assert list(out.metrics) == ["rms_e2"] and np.array_equal(out.metrics["rms_e2"], full.metrics["rms_e2"])
    assert np.array_equal(out.trace, full.trace) and np.count_nonzero(out.trace[:, :, loop.n_y :]) > 0


def test_a_diverging_run_of_a_specialised_kernel_stops_where_the_full_one_does():
    loop, values = assemble_with_values(ac.Plant(2, ["x1**2"], [5.0]), GAINS, ac.laws.NoCompensation(), COS)
    sim = ac.SimulationSettings(t_end=3.0, dt=1e-3, bound=1e3)
    X0 = np.array([[20.0, 0.0], [0.1, 0.0]])
    params = np.tile(loop.pack(values), (2, 1))
    full = run_batch(loop, X0, params, sim=sim)
    out = run_batch(loop, X0, params, sim=sim, metrics=["iae_e1"])
    assert full.status[0, 0] != 0 and full.status[1, 0] == 0
    assert np.array_equal(out.status, full.status)
    assert np.isnan(out.metrics["iae_e1"][0]) and out.metrics["iae_e1"][1] == full.metrics["iae_e1"][1]


@pytest.mark.parametrize(("metrics", "says"), [
    (["iae_e3"], "unknown metric 'iae_e3'"), ("iae_e1", "must be a list"), ([], "no metric was named"),
    (7, "must be a list")])  # fmt: skip
def test_bad_metrics_are_refused_by_name(metrics, says):
    loop, X0, params, sim = _loop("continuous")
    with pytest.raises(InputError, match=says) as err:
        run_batch(loop, X0, params, sim=sim, metrics=metrics)
    assert err.value.field == "metrics"
    if says.startswith("unknown"):
        assert "iae_e1, iae_e2" in str(err.value)


def test_a_sweep_runs_the_kernel_of_its_metrics(monkeypatch):
    from adaptcomp import batch
    from adaptcomp.sweep import sweep

    seen = []
    real = batch.kernel_for
    monkeypatch.setattr(
        batch, "kernel_for", lambda loop, method, opts=None: seen.append(opts) or real(loop, method, opts)
    )
    df = sweep("yoo-yang-2005", {"plant.theta[0]": [0.2, 0.4]}, laws=["proposed"], metrics=["iae_e1"],
               progress=False)  # fmt: skip
    assert [o.metrics for o in seen] == [("iae_e1",)] and df["iae_e1"].notna().all()


def test_on_numba_a_specialised_batch_is_the_c_one(monkeypatch):
    """The numba template zeroes the outputs a specialised kernel leaves alone, as the C one does: the same
    numbers (to 1e-12, as tests/test_cbackend.py demands of the two backends), which the C batch above
    shows are the full kernel's.  One numba batch (its parallel loop compiles in 5-8 s), not two."""
    loop, X0, params, sim = _loop("leakage")
    c = run_batch(loop, X0, params, sim=sim, metrics=DEFAULT_METRICS)
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "numba")
    out = run_batch(loop, X0, params, sim=sim, metrics=DEFAULT_METRICS)
    backends = {key[-1] == "c": k.backend for key, k in engine.entry(loop).kernels.items() if key[1].metrics}
    assert backends == {True: "c", False: "numba"} or cbackend.compiler() is None
    assert np.array_equal(out.status, c.status)
    for name in DEFAULT_METRICS:
        assert np.allclose(out.metrics[name], c.metrics[name], rtol=1e-12, atol=0, equal_nan=True), name


def test_a_single_run_records_only_what_its_result_returns():
    """The other half of part 2: every state and signal a run records is a column of its Result, with the
    recorded values (so nothing is recorded that is not returned)."""
    from adaptcomp.kernel.engine import integrate, kernel_for
    from adaptcomp.kernel.loop import assemble_with_values

    plant = ac.Plant(2, friction=ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1))
    law = ac.laws.SpeedGradient(gamma=120)
    realism = Realism(model=ac.Model(CASE, THETA), controller=ac.Sampled(ts=2e-3, substeps=4, delay=True),
                      sensors=ac.Sensors(velocity="difference"), actuator=ac.Actuator(u_max=5.0))  # fmt: skip
    res = ac.simulate(plant, GAINS, law, COS, x0=[0.5, 0.0], t_end=0.5, **realism_kwargs(realism))
    loop, values = assemble_with_values(plant, GAINS, law, COS, realism)
    run = integrate(kernel_for(loop), loop, np.array([0.5, 0.0]), loop.pack(values), t0=0.0, dt=2e-3, nsteps=250,
                    record_every=1, bound=1e6)  # fmt: skip
    cols = res.columns()
    names = {j: ("z_" + nm if loop.n <= j < loop.n + loop.n_z else nm) for j, nm in enumerate(loop.state_names)}
    for j, nm in names.items():
        assert np.array_equal(cols[nm], run.Y[:, j]), nm
    for j, nm in enumerate(loop.output_names):
        assert np.array_equal(cols[nm], run.O[:, j]), nm
    assert {"u_cmd", "y1", "y2", "friction_w", "mem_y1", "mem_ud"} <= set(cols)


@pytest.mark.parametrize(("window", "count"), [((0.5004, 0.5008), 0), ((0.5, 0.5), 1), ((0.5, 0.501), 2),
                                               ((0.0, 0.5), 501)])  # fmt: skip
def test_windowed_metrics_of_a_batch_at_0_1_and_2_samples_are_those_of_the_recorded_run(window, count):
    """RMS over no sample is NaN, over one |e1| there; a slope needs two samples (NaN below); a window from t0
    holds the first sample: the batch's finish and Result.metrics' series agree at each edge."""
    loop, X0, params, sim = _loop("continuous")
    opts = {"window_start": window[0], "window_end": window[1]}
    keep = ["rms_e1", "theta_hat_slope1", "max_abs_e1_window"]
    out = run_batch(loop, X0[:1], params[:1], sim=sim, options=opts, metrics=keep)
    res = ac.simulate(ac.Plant(2, CASE, list(params[0, :3])), GAINS, ac.laws.SpeedGradient(gamma=120), COS,
                      x0=list(X0[0]), t_end=2.0, dt=1e-3)  # fmt: skip
    ref = res.metrics(**opts)
    inwin = (res.time >= window[0] - 1e-12) & (res.time <= window[1] + 1e-12)
    assert inwin.sum() == count
    for name in keep:
        assert np.isclose(out.metrics[name][0], ref[name], rtol=1e-9, atol=0, equal_nan=True), (name, count)
    if count == 0:
        assert np.isnan(out.metrics["rms_e1"][0]) and np.isnan(out.metrics["theta_hat_slope1"][0])
    else:
        assert out.metrics["rms_e1"][0] == pytest.approx(np.sqrt(np.mean(res.e[inwin, 0] ** 2)), rel=1e-12)
        assert np.isnan(out.metrics["theta_hat_slope1"][0]) == (count < 2)


def test_a_slope_far_from_t_0_keeps_its_digits():
    """theta_hat's slope over a window at t = 1e4: its times are taken from window_start (as tau), so that the
    sums of tau^2 do not cancel; from t itself the slope would lose about 7 digits."""
    law = ac.laws.SpeedGradient(gamma=120)
    res = ac.simulate(ac.Plant(2, CASE, THETA), GAINS, law, COS, x0=[0.5, 0.0], t0=1e4, t_end=1e4 + 2.0, dt=1e-3)
    opts = {"window_start": 1e4 + 0.5, "window_end": 1e4 + 1.5}
    got = res.metrics(**opts)["theta_hat_slope1"]
    w = (res.time >= opts["window_start"] - 1e-12) & (res.time <= opts["window_end"] + 1e-12)
    tau = res.time[w] - opts["window_start"]
    want = np.polyfit(tau, res.theta_hat[w, 0], 1)[0]
    assert got == pytest.approx(want, rel=1e-10)
    loop, values = assemble_with_values(ac.Plant(2, CASE, THETA), GAINS, law, COS)
    sim = ac.SimulationSettings(t0=1e4, t_end=1e4 + 2.0, dt=1e-3)
    out = run_batch(loop, np.array([[0.5, 0.0]]), loop.pack(values)[None, :], sim=sim, options=opts,
                    metrics=["theta_hat_slope1"])  # fmt: skip
    assert out.metrics["theta_hat_slope1"][0] == pytest.approx(want, rel=1e-10)


def test_the_tail_starts_at_its_sample():
    """max |u| over t >= tail_start holds the sample at tail_start itself (to 1e-12), in the batch and in
    the recorded run: a tail starting where |u| is largest over the rest is that |u|."""
    law = ac.laws.SpeedGradient(gamma=120)
    res = ac.simulate(ac.Plant(2, CASE, THETA), GAINS, law, COS, x0=[0.5, 0.0], t_end=2.0, dt=1e-3)
    u = np.abs(res.u)
    k = 1000 + int(np.argmax(u[1000:]))  # the largest |u| after t = 1: nothing after it is as large
    assert u[k] > u[k + 1 :].max() and u[k] < u[:k].max()
    opts = {"tail_start": float(res.time[k])}
    assert res.metrics(**opts)["max_abs_u_tail"] == u[k]
    loop, values = assemble_with_values(ac.Plant(2, CASE, THETA), GAINS, law, COS)
    out = run_batch(loop, np.array([[0.5, 0.0]]), loop.pack(values)[None, :], sim=ac.SimulationSettings(t_end=2.0),
                    options=opts, metrics=["max_abs_u_tail"])  # fmt: skip
    assert out.metrics["max_abs_u_tail"][0] == u[k]


def test_the_relative_convergence_of_a_parameter_that_is_zero_is_taken_against_1():
    """theta_conv_time_rel_i divides theta_tilde_i by |theta_i|, by 1 where theta_i = 0: the same in the batch
    and in the recorded run."""
    theta = [0.3, 0.0, 0.3]
    law = ac.laws.SpeedGradient(gamma=120)
    res = ac.simulate(ac.Plant(2, CASE, theta), GAINS, law, COS, x0=[0.5, 0.0], t_end=2.0, dt=1e-3)
    opts = {"theta_rtol": 2.1}  # theta_hat2 is still 2-2.13 from 0 here
    want = res.metrics(**opts)["theta_conv_time_rel2"]
    tt = np.abs(res.theta_tilde[:, 1])  # / 1
    above = np.flatnonzero(~(tt < 2.1))
    assert want == (res.time[above[-1] + 1] if above.size else res.time[0]) and 0 < want < 2.0
    loop, values = assemble_with_values(ac.Plant(2, CASE, theta), GAINS, law, COS)
    out = run_batch(loop, np.array([[0.5, 0.0]]), loop.pack(values)[None, :], sim=ac.SimulationSettings(t_end=2.0),
                    options=opts, metrics=["theta_conv_time_rel2"])  # fmt: skip
    assert out.metrics["theta_conv_time_rel2"][0] == want
