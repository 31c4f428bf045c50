"""The sampled-data controller written once (adaptcomp.program): its stages, the parts' declarations, and the
alpha-beta velocity estimator that proves the contract.

The estimator is stated in ``sensors.py`` alone; these tests hold that it works everywhere the sample program
goes: simulate on both backends (bit for bit), batches and sweeps, the Controller (bit for bit), the exported
C (1e-12), scenario files and ``adaptcomp check``.
"""

import ctypes
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.deploy.export import ctypes_structs, export_c
from adaptcomp.files.scenario import loads
from adaptcomp.kernel.loop import STATE_PARTS, assemble_with_values
from adaptcomp.kernel.program import Clip, ContractError, build
from adaptcomp.parts.realism import Realism
from adaptcomp.sweep import SweepError

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the exported C is not compiled")
CASE = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")
Q = 2 * np.pi / 4096  # a 4096-count encoder
AB = ac.Sensors(quantize={"x1": Q}, velocity="alpha-beta", alpha=0.5, beta=0.1)


def _run(sensors, law=None, backend=None, t_end=1.0, **kw):
    env = os.environ.get("ADAPTCOMP_BACKEND")
    if backend:
        os.environ["ADAPTCOMP_BACKEND"] = backend
    try:
        return ac.simulate(ac.Plant(2, CASE, THETA), GAINS, law or ac.laws.SpeedGradient(gamma=120), COS,
                           x0=[0.5, 0.0], t_end=t_end, model=ac.Model(CASE, THETA),
                           controller=ac.Sampled(ts=1e-3, substeps=2), sensors=sensors, **kw)  # fmt: skip
    finally:
        if backend:
            if env is None:
                os.environ.pop("ADAPTCOMP_BACKEND")
            else:
                os.environ["ADAPTCOMP_BACKEND"] = env


def _alpha_beta(y1, ts, alpha, beta):
    """The filter's recursion in NumPy: the velocity estimate of each sample."""
    xh, v, out = y1[0], 0.0, np.empty(y1.size)
    out[0] = 0.0
    for k in range(1, y1.size):
        xp = xh + ts * v
        r = y1[k] - xp
        v = v + beta / ts * r
        xh = xp + alpha * r
        out[k] = v
    return out


# -- the alpha-beta estimator, everywhere --------------------------------------------------------------------


def test_the_alpha_beta_estimate_is_its_recursion_on_the_encoder_counts():
    res = _run(AB)
    y1, y2 = res.extra["y1"], res.extra["y2"]
    assert np.array_equal(y1, Q * np.rint(res.x[:, 0] / Q))  # the encoder's counts
    assert np.allclose(y2, _alpha_beta(y1, 1e-3, 0.5, 0.1), rtol=0, atol=1e-9)
    assert y2[0] == 0.0
    # it tracks the true velocity, a fifth as noisy as the difference of the counts (q / Ts = 1.5 rad/s)
    err = np.max(np.abs(y2[200:] - res.x[200:, 1]))
    assert err < 0.25 and err < np.max(np.abs(np.diff(y1)[199:] / 1e-3 - res.x[200:, 1])) / 5
    assert {"mem_x1_est", "mem_v"} <= set(res.columns())


def test_the_alpha_beta_estimate_on_the_c_backend_equals_numba_bit_for_bit():
    if CC is None:
        pytest.skip("no C compiler (cc): the C backend is not available")
    a, b = _run(AB, backend="numba"), _run(AB, backend="c")
    for name in ("u", "theta_hat", "x"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_the_controller_with_the_alpha_beta_estimator_replays_the_run_bit_for_bit():
    res = _run(AB, law=ac.laws.Huang(q="1"))
    ctl = ac.Controller(GAINS, ac.laws.Huang(q="1"), COS, model=ac.Model(CASE, THETA), ts=1e-3,
                        sensors=AB.estimator())  # fmt: skip
    U, TH = ctl.run(res.time, np.column_stack([res.extra["y1"], res.extra["y2"]]))
    assert np.array_equal(U, res.u) and np.array_equal(TH, res.theta_hat)
    assert "alpha-beta" in repr(ctl)


@needs_cc
def test_the_exported_c_with_the_alpha_beta_estimator_equals_the_run(tmp_path):
    res = _run(AB)
    ex = export_c(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=ac.Model(CASE, THETA), ts=1e-3,
                  sensors=AB.estimator())  # fmt: skip
    ex.write(tmp_path)
    src = (tmp_path / "fc_controller.c").read_text()
    header = (tmp_path / "fc_controller.h").read_text()
    assert "x1_est" in header and "sens_alpha" in header and "alpha" not in src.split("fc_measure")[0].split("{")[0]
    lib = tmp_path / "lib.so"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-o",
                    str(lib), str(tmp_path / "fc_controller.c"), "-lm"], check=True)  # fmt: skip
    c = ctypes.CDLL(str(lib))
    Params, State = ctypes_structs(ex)
    p, s = Params(), State()
    c.fc_default_params(ctypes.byref(p))
    assert p.sens_alpha[0] == 0.5 and p.sens_beta[0] == 0.1
    vp = ctypes.c_void_p
    c.fc_reset.argtypes = [vp, vp, ctypes.c_double, vp, vp]
    c.fc_step.argtypes = [vp, vp, ctypes.c_double, vp, vp, vp]
    y, u = (ctypes.c_double * 2)(), ctypes.c_double()
    U = np.empty(res.time.size)
    for i, t in enumerate(res.time):
        y[:] = [res.extra["y1"][i], 123.0]  # y[1] is not read: the estimator computes x2
        if i == 0:
            assert c.fc_reset(ctypes.byref(s), ctypes.byref(p), t, y, None) == 0
        assert c.fc_step(ctypes.byref(s), ctypes.byref(p), t, y, None, ctypes.byref(u)) == 0
        U[i] = u.value
    assert np.allclose(U, res.u, rtol=1e-12, atol=1e-12)
    assert s.v_prev == pytest.approx(res.extra["y2"][-1], rel=1e-12, abs=1e-12)


def test_the_alpha_beta_gains_are_a_sweep_axis_whose_runs_are_single_runs():
    table = ac.sweep(loads(_SCENARIO), {"sensors.alpha": [0.3, 0.6]}, metrics=["rms_e1", "iae_e1"])
    assert sorted(table["sensors.alpha"]) == [0.3, 0.6] and set(table["status"]) == {"ok"}
    for a in (0.3, 0.6):
        sc = loads(_SCENARIO.replace("alpha = 0.5", f"alpha = {a}"))
        m = sc.run(sc.laws[0]).metrics(**sc.metrics)
        row = table[table["sensors.alpha"] == a].iloc[0]
        assert row["iae_e1"] == pytest.approx(m["iae_e1"], rel=1e-12)
        assert row["rms_e1"] == pytest.approx(m["rms_e1"], rel=1e-12)
    with pytest.raises(SweepError, match="the base sensors have no filter \\(velocity = 'filtered', tau\\)"):
        ac.sweep(loads(_SCENARIO), {"sensors.tau": [0.01]})
    with pytest.raises(SweepError, match="sensors has no number 'gain'; its numbers: noise"):
        ac.sweep(loads(_SCENARIO), {"sensors.gain": [0.01]})


_SCENARIO = f"""
[plant]
order = 2
basis = ["sign(x2)", "x1", "x2"]
theta = [0.3, 0.1, 0.3]
x0 = [0.5, 0.0]
[control]
gains = [10.0, 5.0]
[reference]
x1d = "cos(t)"
[simulation]
t_end = 0.5
[controller]
ts = 1e-3
substeps = 2
[sensors]
quantize = {{x1 = {Q!r}}}
velocity = "alpha-beta"
alpha = 0.5
beta = 0.1
[[laws]]
law = "sg"
gamma = 120
"""


def test_a_scenario_file_takes_the_alpha_beta_estimator_and_check_shows_it(tmp_path):
    sc = loads(_SCENARIO)
    assert sc.realism.sensors.velocity == "alpha-beta" and sc.realism.sensors.beta == 0.1
    res = sc.run(sc.laws[0])
    assert res.status == "ok"
    f = tmp_path / "ab.toml"
    f.write_text(_SCENARIO)
    out = subprocess.run([sys.executable, "-m", "adaptcomp", "check", str(f)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "alpha-beta" in out.stdout


@pytest.mark.parametrize(
    ("kw", "field", "match"),
    [
        ({"velocity": "alpha-beta", "alpha": 0.5}, "beta", "needs alpha and beta"),
        ({"velocity": "alpha-beta", "alpha": 0.0, "beta": 0.1}, "alpha", "alpha must be"),
        ({"velocity": "alpha-beta", "alpha": 1.5, "beta": 1.2}, "beta", "2 alpha \\+ beta < 4"),
        ({"velocity": "filtered", "tau": 0.01, "alpha": 0.5}, "alpha", "a gain of velocity = 'alpha-beta'"),
        ({"velocity": "alphabeta"}, "velocity", "alpha-beta"),
    ],
)
def test_bad_alpha_beta_settings_are_refused_naming_the_field(kw, field, match):
    with pytest.raises(ac.InputError, match=match) as err:
        ac.Sensors(**kw)
    assert err.value.field == field


# -- the program -------------------------------------------------------------------------------------------


def _loop(**realism):
    return assemble_with_values(ac.Plant(2, CASE, THETA), GAINS, ac.laws.SpeedGradient(gamma=120), COS,
                                Realism(model=ac.Model(CASE, THETA), **realism)).loop  # fmt: skip


def test_the_program_orders_the_parts_stages_and_names_their_memories():
    loop = _loop(controller=ac.Sampled(1e-3, substeps=1, delay=True), sensors=ac.Sensors(velocity="filtered", tau=0.01),
                 actuator=ac.Actuator(u_max=5.0, rate_max=100.0))  # fmt: skip
    prog = loop.sampled.program
    assert [m.name for m in prog.memories] == ["y1_prev", "v_prev", "u_delayed", "u_prev"]
    applied = [str(t) for t, _ in prog.actuate]
    assert applied.index("u_delay") < applied.index("u_rated")  # the delay, then the rate limit
    assert prog.applied.name == "u_rated" and isinstance(dict(prog.actuate)[prog.applied], Clip)
    assert loop.names_of("memory") == ["mem_y1", "mem_v", "mem_ud", "mem_u"]
    # the layout: every part of y named, in order, covering it
    sizes = dict(loop.state_sizes())
    assert list(sizes) == list(STATE_PARTS) and sum(sizes.values()) == loop.n_y
    assert loop.indices("memory") == list(range(loop.n_y - 4, loop.n_y))


def test_a_program_part_that_measures_a_channel_twice_or_forgets_a_memory_is_refused():
    class Twice:
        def sample_equations(self, ctx):
            ctx.measure(0, ctx.x[0])
            ctx.measure(0, ctx.x[0])
            ctx.measure(1, ctx.x[1])

    class Forgets:
        def sample_equations(self, ctx):
            ctx.memory("m", "mem_m", "a memory without a next value")

    blocks = []

    def block(name, shape):
        from adaptcomp.kernel.loop import _block

        blocks.append(_block(name, shape))
        return blocks[-1]

    with pytest.raises(ContractError, match="each of y1..y2 once"):
        build(2, Twice(), [], block)
    with pytest.raises(ContractError, match="memory m has no value for the next sample"):
        build(2, None, [Forgets()], block)


def test_no_printer_knows_a_feature_by_name():
    """The templates and the export's skeleton name no sensor, actuator or delay: only the program's stages."""
    import adaptcomp

    root = os.path.dirname(adaptcomp.__file__)
    kernel = os.path.join(root, "kernel")
    fixed = (
        open(os.path.join(kernel, "kernel_template.py")).read() + open(os.path.join(kernel, "kernel_template.c")).read()
    )
    for word in ("MEM_", "RATE_OFF", "IU", "IXD", "u_delayed", "y1_prev", "rate_max", "velocity", "tau", "PROJECT"):
        assert word not in fixed, word
    export = "".join(open(os.path.join(root, "deploy", f)).read() for f in ("export.py", "cprint.py", "cfiles.py"))
    for word in ("y1_prev", "u_delayed", "u_prev", "v_prev", "rate_max", '"filtered"', '"difference"'):
        assert word not in export, word


def test_the_controllers_velocity_estimator_comes_from_the_sensors_and_refuses_simulated_noise():
    with pytest.raises(ac.InputError, match="noise and quantization happen before") as err:
        ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=ac.Model(CASE, THETA), ts=1e-3,
                      sensors=ac.Sensors(noise=[1e-3, 0.0], velocity="difference"))  # fmt: skip
    assert err.value.field == "sensors"
    with pytest.raises(ac.InputError, match="give the velocity estimator once"):
        ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=ac.Model(CASE, THETA), ts=1e-3,
                      sensors=AB.estimator(), velocity="difference")  # fmt: skip
    assert json.dumps(AB.estimator().as_dict()) == '{"seed": 0, "velocity": "alpha-beta", "alpha": 0.5, "beta": 0.1}'


# -- what mutation testing found (docs/mutation.md, the ninth session) ---------------------------------------


@pytest.mark.parametrize(
    ("sensors", "params", "memories"),
    [
        (ac.Sensors(velocity="difference"), {}, {"y1_prev": "y1 at the previous sample"}),
        (ac.Sensors(velocity="filtered", tau=0.01), {"sens_tau": "the velocity filter's time constant [s]"},
         {"y1_prev": "y1 at the previous sample", "v_prev": "the velocity estimate y2 at the previous sample"}),
        (AB.estimator(), {"sens_alpha": "the alpha-beta filter's position gain alpha (0 < alpha <= 1)",
                          "sens_beta": "the alpha-beta filter's velocity gain beta (0 < beta < 4 - 2 alpha)"},
         {"x1_est": "the alpha-beta filter's position estimate",
          "v_prev": "the velocity estimate y2 at the previous sample"}),
    ],
)  # fmt: skip
def test_the_exported_header_says_what_each_gain_and_memory_of_an_estimator_is(sensors, params, memories):
    """The gains' blocks are declared before the estimator states them (the packing's order): their docs were
    lost, and the header said ``sens_tau[1];  /* sens_tau */``."""
    ex = export_c(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=ac.Model(CASE, THETA), ts=1e-3,
                  sensors=sensors)  # fmt: skip
    header = ex.files["fc_controller.h"]
    for name, doc in params.items():
        assert f"fc_real {name}[1];  /* {doc} */" in header, name
    for name, doc in memories.items():
        assert f"fc_real {name};  /* memory: {doc} */" in header, name


def test_each_stage_of_the_program_leaves_its_measurement_memories_and_applied_u():
    prog = _loop(controller=ac.Sampled(1e-3, substeps=1, delay=True), sensors=ac.Sensors(velocity="filtered", tau=0.01),
                 actuator=ac.Actuator(u_max=5.0, rate_max=100.0)).sampled.program  # fmt: skip
    names = {stage: [str(s) for s in prog.outputs(stage)] for stage in ("measure", "start", "actuate")}
    assert names == {
        "measure": ["ym1", "ym2", "y1_prev_next", "v_prev_next"],
        "start": ["y1_prev", "v_prev", "u_delayed", "u_prev", "ym2"],
        "actuate": ["u_rated", "u_delayed_next", "u_prev_next"],
    }
    assert prog.assigns("measure", prog.y[1]) and not prog.assigns("actuate", prog.y[1])
    assert dict(prog.start)[prog.memories[0].symbol] == prog.y[0] and dict(prog.start)[prog.y[1]] == 0


def _block(name, shape):
    from adaptcomp.kernel.loop import _block

    return _block(name, shape)


def test_a_program_part_that_declares_a_memory_twice_or_assigns_a_name_twice_is_refused():
    class TwoMemories:
        def sample_equations(self, ctx):
            m = ctx.memory("m", "mem_m", "a memory")
            ctx.remember(m, ctx.u)
            ctx.memory("m", "mem_m2", "the same name again")

    class TwoSignals:
        def sample_equations(self, ctx):
            ctx.assign("lim", ctx.u)
            ctx.assign("lim", 2 * ctx.u)

    with pytest.raises(ContractError, match="^the sampled-data controller has two memories named 'm'$"):
        build(2, None, [TwoMemories()], _block)
    with pytest.raises(ContractError, match="^the sampled-data controller assigns 'lim' twice$"):
        build(2, None, [TwoSignals()], _block)


def test_a_parameter_block_keeps_the_first_doc_given_and_none_if_it_never_gets_one():
    class Gains:
        def sample_equations(self, ctx):
            ctx.param("g", 1)  # declared early, as the sensors declare their gains' blocks
            ctx.param("g", 1, "the gain g")
            ctx.param("g", 1, "another doc")
            ctx.param("h", 1)

    assert build(2, None, [Gains()], _block).docs == {"g": "the gain g"}


@pytest.mark.parametrize("velocity", ["difference", "filtered"])
def test_the_difference_and_filtered_estimates_start_at_zero_and_are_their_recursions(velocity):
    tau = 0.01 if velocity == "filtered" else None
    res = _run(ac.Sensors(quantize={"x1": Q}, velocity=velocity, tau=tau), t_end=0.2)
    y1, y2 = res.extra["y1"], res.extra["y2"]
    a = np.exp(-1e-3 / 0.01) if tau else 0.0
    want = np.zeros(y1.size)
    for k in range(1, y1.size):
        want[k] = a * want[k - 1] + (1 - a) * (y1[k] - y1[k - 1]) / 1e-3
    assert y2[0] == 0.0 and np.abs(want).max() > 0.1
    assert np.allclose(y2, want, rtol=0, atol=1e-9)
