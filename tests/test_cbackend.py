"""The C backend (adaptcomp.cbackend): the same generated blocks as the numba kernel, compiled by cc.

Both backends must give the same run to 1e-12 (relative to the signal's size) on every kind of loop:
each law of the paper, each integration method, a third-order plant with powers, a reference from
samples, a reference model, and a sampled-data loop with a truth that is not the model, noise,
quantization, a velocity from a difference, saturation, a rate limit, a delay, a projection and a
leakage.  On this machine they are bit for bit, which the test reports but does not demand.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp import cbackend, engine

needs_cc = pytest.mark.skipif(cbackend.compiler() is None, reason="no C compiler (cc): the C backend is not built")
CASE = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")


def both(monkeypatch, *args, **kw):
    """The same simulate on numba and on C: (numba result, C result)."""
    out = {}
    for b in ("numba", "c"):
        monkeypatch.setenv("ADAPTCOMP_BACKEND", b)
        out[b] = ac.simulate(*args, **kw)
    return out["numba"], out["c"]


def assert_same(a, b, tol=1e-12):
    assert a.time.shape == b.time.shape and a.status == b.status
    for name in ("x", "theta_hat", "u", "e"):
        x, y = getattr(a, name), getattr(b, name)
        scale = max(1.0, float(np.max(np.abs(x))))
        assert np.max(np.abs(x - y)) <= tol * scale, name


CONTINUOUS = {
    "sg, rk4": dict(law=ac.laws.SpeedGradient(gamma=120), method="rk4"),
    "huang, heun": dict(law=ac.laws.Huang(q="1 + x1**2"), method="heun"),
    "gradient, euler": dict(law=ac.laws.Gradient(gamma=[50, 10, 10]), method="euler"),
    "friedland-park": dict(law=ac.laws.FriedlandPark(alpha=20.0, mu=0.5, v_eps=1e-2), method="rk4", coulomb=True),
    "yazdizadeh-khorasani": dict(
        law=ac.laws.YazdizadehKhorasani(g="tanh(v) + v", k_max=5.0), method="rk4", coulomb=True
    ),  # fmt: skip
    "liao-chien": dict(law=ac.laws.LiaoChien(g="2*v"), method="rk4", coulomb=True),
    "none": dict(law=ac.laws.NoCompensation(), method="rk4"),
    "sg, robust": dict(
        law=ac.laws.SpeedGradient(gamma=120, e_mod=0.1, projection=([-1, -1, -1], [1, 1, 1])), method="rk4"
    ),  # fmt: skip
}


@needs_cc
@pytest.mark.parametrize("name", list(CONTINUOUS))
def test_c_equals_numba_for_each_law_and_method(name, monkeypatch):
    case = CONTINUOUS[name]
    plant = ac.Plant(2, ["sign(x2)"], [0.3]) if case.get("coulomb") else ac.Plant(2, CASE, THETA)
    a, b = both(monkeypatch, plant, GAINS, case["law"], COS, x0=[0.5, 0.0], t_end=3.0, dt=1e-3,
                method=case["method"])  # fmt: skip
    assert a.info["backend"] == "numba" and b.info["backend"] == "c"
    assert_same(a, b)


@needs_cc
def test_c_equals_numba_on_a_third_order_plant_with_powers_and_a_sampled_reference(monkeypatch):
    """x1**3 and 1/(1 + x2**2) (integer powers: numba multiplies, so must the C), a reference from samples."""
    plant = ac.Plant(3, ["x1**3", "x2/(1 + x2**2)", "tanh(x3)", "sin(x1)*exp(-x2**2)"], [0.2, -0.3, 0.5, 0.1])
    control = ac.LinearizingControl(poles=[-3, -4, -5])
    ref = ac.ReferenceModel(samples=[[0.0, 0.0], [1.0, 0.5], [2.5, -0.5], [4.0, 0.2]], bandwidth=8.0)
    a, b = both(monkeypatch, plant, control, ac.laws.SpeedGradient(gamma=20), ref, x0=[0.1, 0.0, 0.0], t_end=4.0,
                dt=1e-3)  # fmt: skip
    assert_same(a, b)
    assert np.abs(a.x).max() > 0.1  # it moved


@needs_cc
@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_c_equals_numba_with_adaptation_frozen_and_resumed(monkeypatch, sampled):
    """The adaptation gate writes its state where the loop records (rhs_out, ctrl): translated to C, the same."""
    kw = dict(controller=ac.Sampled(ts=1e-3, substeps=1)) if sampled else {}
    a, b = both(monkeypatch, ac.Plant(2, CASE, THETA), GAINS, ac.laws.Huang(q="1"), COS, x0=[0.5, 0.0], t_end=3.0,
                dt=1e-3, adapt=[(0.0, 1.0), (2.0, float("inf"))], **kw)  # fmt: skip
    assert_same(a, b)
    assert np.array_equal(a.theta_hat, b.theta_hat) and np.array_equal(a.z, b.z)  # measured: bit for bit
    frozen = a.theta_hat[(a.time >= 1.0) & (a.time < 2.0 - 1e-9)]
    assert np.all(frozen == frozen[0])


@needs_cc
def test_c_equals_numba_on_a_realistic_sampled_data_loop(monkeypatch):
    plant = ac.Plant(
        2, friction=ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1), forces=["0.1*x1"]
    )
    model = ac.Model(CASE, THETA)
    law = ac.laws.SpeedGradient(gamma=120, sigma=0.01, projection=([-1, -1, -1], [1, 1, 1]), dead_zone=1e-3)
    kw = dict(x0=[0.5, 0.0], t_end=2.0, model=model, controller=ac.Sampled(ts=2e-3, substeps=20, delay=True),
              sensors=ac.Sensors(noise=[1e-4, 0.0], seed=4, quantize={"x1": 1e-4}, velocity="difference"),
              actuator=ac.Actuator(u_max=3.0, rate_max=400.0))  # fmt: skip
    a, b = both(monkeypatch, plant, GAINS, law, COS, **kw)
    assert_same(a, b)
    kw["sensors"] = ac.Sensors(velocity="filtered", tau=5e-3)
    a, b = both(monkeypatch, plant, GAINS, ac.laws.Huang(q="1"), COS, **kw)
    assert_same(a, b)


@needs_cc
def test_a_diverging_run_stops_at_the_same_step_with_the_same_status(monkeypatch):
    plant = ac.Plant(2, ["x1**2"], [5.0])  # no compensation: x1'' = 5 x1^2 + ... escapes in finite time
    a, b = both(monkeypatch, plant, GAINS, ac.laws.NoCompensation(), COS, x0=[20.0, 0.0], t_end=5.0, dt=1e-3,
                bound=1e3, on_divergence="return")  # fmt: skip
    assert a.status == b.status == "diverged" and a.message == b.message
    assert np.array_equal(a.x, b.x)


def test_the_translator_refuses_what_it_does_not_know():
    blocks = {"constants": "NY = 1", "loop": "def refs(t, p, rb):\n    rb[0] = {1: 2}[0]\n", "project": "",
              "sampled": "", "step": "", "metrics": ""}  # fmt: skip
    with pytest.raises(cbackend.Untranslatable):
        cbackend.translate(blocks)
    blocks["loop"] = "def refs(t, p, rb):\n    x = t**2 + t**-3 + t**0.5\n    rb[0] = x if t > 0 else -x\n"
    text = cbackend.translate(blocks)
    assert "ipow(t, 2)" in text and "ipow(t, -3)" in text and "pow(t, 0.5)" in text and "double x;" in text


def test_a_bad_backend_is_refused_by_name(monkeypatch):
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "fortran")
    with pytest.raises(ac.InputError, match="ADAPTCOMP_BACKEND = 'fortran'.*auto, c, numba"):
        cbackend.backend()


@needs_cc
def test_a_kernel_the_c_cannot_build_falls_back_to_numba_with_one_warning(monkeypatch, capsys):
    def broken(*a, **k):
        raise cbackend.CompileError("cc failed: test")

    monkeypatch.setattr(cbackend, "load", broken)
    monkeypatch.setattr(engine, "_FELL_BACK", set())
    plant = ac.Plant(2, ["sin(x1)", "x2"], [0.2, 0.1])  # a structure no other test compiles
    law = ac.laws.SpeedGradient(gamma=7)
    r1 = ac.simulate(plant, GAINS, law, COS, x0=[0.5, 0.0], t_end=0.1, dt=1e-3)
    ac.simulate(plant, GAINS, law, COS, x0=[0.5, 0.0], t_end=0.1, dt=1e-3)
    assert r1.info["backend"] == "numba"
    assert capsys.readouterr().err.count("running it on numba") == 1
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")  # asked for: no fallback
    with pytest.raises(cbackend.CompileError, match="cc failed: test"):
        ac.simulate(plant, GAINS, ac.laws.SpeedGradient(gamma=8), COS, x0=[0.5, 0.0], t_end=0.1, dt=1e-3)


def test_without_a_compiler_auto_runs_numba(monkeypatch):
    monkeypatch.setattr(cbackend, "compiler", lambda: None)
    plant = ac.Plant(2, CASE, THETA)
    res = ac.simulate(plant, GAINS, ac.laws.Gradient(gamma=5), COS, x0=[0.5, 0.0], t_end=0.1, dt=1e-3)
    assert res.info["backend"] == "numba"


def test_the_c_backend_without_a_compiler_is_a_set_up_error_naming_the_compiler(monkeypatch, tmp_path, capsys):
    """ADAPTCOMP_BACKEND=c and no compiler: exit 2 with what was looked for, not an "internal error"; nothing runs."""
    from adaptcomp.cli import main
    from adaptcomp.errors import SetupError
    from adaptcomp.files.scenario import packaged

    monkeypatch.setattr(cbackend, "compiler", lambda: None)
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(SetupError, match="no C compiler was found: looked for cc, gcc and clang on PATH") as exc:
        ac.simulate(ac.Plant(2, CASE, THETA), GAINS, ac.laws.Gradient(gamma=5), COS, x0=[0.5, 0.0], t_end=0.1)
    assert exc.value.field == "ADAPTCOMP_BACKEND"
    monkeypatch.setenv("CC", "/no/such/cc")
    out = tmp_path / "out"
    assert main(["run", str(packaged("coulomb-servo")), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ADAPTCOMP_BACKEND = 'c'") and "CC = '/no/such/cc'" in err, err
    assert "internal error" not in err and "laws[" not in err and not out.exists()


SCRIPT = textwrap.dedent("""
    import json, sys
    import adaptcomp as ac
    from adaptcomp import cbackend
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[float(sys.argv[1]), 0.1, 0.3])
    res = ac.simulate(plant, ac.LinearizingControl(gains=[10, 5]), ac.laws.SpeedGradient(gamma=120),
                      ac.Reference("cos(t)"), x0=[0.5, 0], t_end=1, dt=1e-3)
    from adaptcomp.kernel._memo import STRUCTURES
    (entry,) = STRUCTURES.values()
    (k,) = entry.kernels.values()
    print(json.dumps({"compiled": k.module.compiled, "x": res.x[-1].tolist(), "digest": k.digest,
                      "backend": res.info["backend"], "generated": bool(entry.blocks)}))
""")


def _process(theta: str, cache) -> tuple[dict, str]:
    env = {**os.environ, "ADAPTCOMP_CACHE_DIR": str(cache), "ADAPTCOMP_BACKEND": "c"}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, theta], env=env, capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


@needs_cc
def test_a_new_process_loads_the_c_kernel_from_disk_and_a_damaged_one_heals(tmp_path):
    first, _ = _process("0.3", tmp_path)
    second, err = _process("0.9", tmp_path)
    assert first["compiled"] and not second["compiled"] and not err  # loaded, not compiled, in the second
    assert first["generated"] and not second["generated"]  # found through the index: no source generated
    assert first["digest"] == second["digest"] and first["x"] != second["x"] and first["backend"] == "c"
    (so,) = tmp_path.glob("kernel_*.so")
    so.write_bytes(so.read_bytes()[:100])  # truncated
    third, err = _process("0.3", tmp_path)
    assert third["compiled"] and third["x"] == first["x"] and third["generated"]
    assert err.count("adaptcomp: ") == 1 and "changed or damaged" in err and "Traceback" not in err
    fourth, err = _process("0.3", tmp_path)
    assert not fourth["compiled"] and not err  # healed for good
    (index,) = tmp_path.glob("index_*.txt")
    index.write_text("../../elsewhere")  # an index that names no kernel of ours: generated again, quietly
    fifth, err = _process("0.3", tmp_path)
    assert fifth["generated"] and not fifth["compiled"] and not err and fifth["x"] == first["x"]
    assert index.read_text() == first["digest"]


def _batch(monkeypatch, backend, loop, values, sim, n=24, **kw):
    from adaptcomp.kernel.batch import run_batch

    monkeypatch.setenv("ADAPTCOMP_BACKEND", backend)
    rng = np.random.default_rng(3)
    params = np.tile(loop.pack(values), (n, 1))
    params[:, :3] *= rng.uniform(0.5, 1.5, (n, 3))
    X0 = rng.uniform(-1, 1, (n, loop.n))
    return run_batch(loop, X0, params, sim=sim, options={"after": 1.0}, **kw)


@needs_cc
@pytest.mark.parametrize("sampled", [False, True])
def test_a_c_batch_equals_the_numba_batch_and_does_not_depend_on_the_threads(monkeypatch, sampled):
    from adaptcomp.kernel.loop import assemble_with_values
    from adaptcomp.parts.realism import Realism
    from adaptcomp.simulate import settings_for

    plant = ac.Plant(2, CASE, THETA)
    realism = Realism()
    if sampled:
        realism = Realism(model=ac.Model(CASE, THETA), controller=ac.Sampled(ts=2e-3, substeps=4),
                          sensors=ac.Sensors(noise=[1e-3, 0.0], seed=1, velocity="difference"),
                          actuator=ac.Actuator(u_max=5.0))  # fmt: skip
    loop, values = assemble_with_values(plant, GAINS, ac.laws.SpeedGradient(gamma=120), COS, realism)
    sim = settings_for(realism, t_end=2.0, dt=2e-3 if sampled else 1e-3)
    a = _batch(monkeypatch, "numba", loop, values, sim, trace_every=50)
    b = _batch(monkeypatch, "c", loop, values, sim, trace_every=50)
    monkeypatch.setattr(cbackend, "_THREADS", [1])
    c = _batch(monkeypatch, "c", loop, values, sim, trace_every=50)
    assert np.array_equal(a.status, b.status) and (a.status[:, 0] == 0).all()
    for key in a.metrics:
        assert np.allclose(a.metrics[key], b.metrics[key], rtol=1e-12, atol=0, equal_nan=True), key
        assert np.array_equal(b.metrics[key], c.metrics[key], equal_nan=True), key
    assert np.allclose(a.trace, b.trace, rtol=1e-12, atol=1e-300) and np.array_equal(b.trace, c.trace)


@needs_cc
def test_the_controller_is_the_same_on_both_backends(monkeypatch):
    """Controller.run and .step on C and on numba: the same u_k and theta_hat_k on a realistic log."""
    model = ac.Model(CASE, THETA)
    law = ac.laws.SpeedGradient(gamma=120, sigma=0.01, projection=([-1, -1, -1], [1, 1, 1]))
    act = ac.Actuator(u_max=3.0, rate_max=400.0)
    res = ac.simulate(ac.Plant(2, CASE, [0.4, 0.2, 0.2]), GAINS, law, COS, x0=[0.5, 0.0], t_end=2.0, model=model,
                      controller=ac.Sampled(ts=2e-3, delay=True), actuator=act,
                      sensors=ac.Sensors(velocity="filtered", tau=4e-3))  # fmt: skip
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]])
    out = {}
    for b in ("numba", "c"):
        monkeypatch.setenv("ADAPTCOMP_BACKEND", b)
        ctl = ac.Controller(GAINS, law, COS, model=model, ts=2e-3, delay=True, actuator=act, velocity="filtered",
                            tau=4e-3)  # fmt: skip
        assert ctl._kernel.backend == b
        U, TH = ctl.run(res.time, Y)
        ctl.reset(Y[0], 0.0)
        U2 = np.array([ctl.step(t, y) for t, y in zip(res.time, Y)])
        out[b] = (U, TH, U2, ctl.state)
    for a, c in zip(out["numba"], out["c"]):
        assert np.array_equal(a, c)
    assert np.array_equal(out["c"][0], res.u) and np.array_equal(out["c"][1], res.theta_hat)


@needs_cc
@pytest.mark.parametrize("backend", ["c", "numba"])
@pytest.mark.parametrize("diverging", [False, True], ids=["ok", "diverging"])
def test_the_one_call_run_equals_the_three_calls(monkeypatch, diverging, backend):
    """start_run (refs, init and run in one call, one ctypes call in C: the first segment of a run that is one
    segment) gives the run that the three calls give (a run in segments for progress reports), bit for bit."""
    from adaptcomp.kernel.loop import assemble_with_values

    monkeypatch.setenv("ADAPTCOMP_BACKEND", backend)
    plant = ac.Plant(2, ["x1**2"], [5.0]) if diverging else ac.Plant(2, CASE, THETA)
    loop, values = assemble_with_values(plant, GAINS, ac.laws.SpeedGradient(gamma=120), COS)
    k, p, x0 = engine.kernel_for(loop), loop.pack(values), np.array([20.0 if diverging else 0.5, 0.0])
    kw = dict(t0=0.0, dt=1e-3, nsteps=3001, record_every=7, bound=1e3)
    monkeypatch.setattr(engine, "SEGMENT", 1000)  # progress in segments: refs, init, then run per segment
    runs = [engine.integrate(k, loop, x0, p, **kw, progress=lambda done: None)]  # the three calls (a first call)
    assert k.first_call_seconds is not None and k.backend == backend
    runs.append(engine.integrate(k, loop, x0, p, **kw))  # one call
    a, b = runs
    assert (a.status, a.steps_done, a.index) == (b.status, b.steps_done, b.index)
    assert (a.status.name != "OK") == diverging and (a.steps_done < 3001) == diverging
    for name in ("T", "Y", "O", "y0"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.T.size == (a.steps_done // 7 + 1 if diverging else 3001 // 7 + 2)  # x(t0), every 7th (and the last)
