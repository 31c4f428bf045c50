"""The compensator as a discrete controller (adaptcomp.Controller) and as exported C (adaptcomp export).

Both are the controller of a sampled-data run: on the run's measurements they must give its
u_k and theta_hat_k -- the Python controller bit for bit (it calls the run's own compiled
functions), the C to 1e-12 relative (it prints the same assignments with sympy's C printer;
on this machine it is bit for bit too).
"""

import ctypes
import shutil
import subprocess
import sys

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import lugre_servo
from adaptcomp.deploy.export import ctypes_structs, export_c, export_scenario
from adaptcomp.errors import NotApplicable
from adaptcomp.files.scenario import find, load, loads

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the exported C is not compiled")
CASE = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]
GAINS = ac.LinearizingControl(gains=[10.0, 5.0])
COS = ac.Reference("cos(t)")


def _sim(plant, control, law, ref, x0, t_end, ts=1e-3, model=None, substeps=1, delay=False, sensors=None,
         actuator=None):  # fmt: skip
    res = ac.simulate(plant, control, law, ref, x0=x0, t_end=t_end, model=model,
                      controller=ac.Sampled(ts=ts, substeps=substeps, delay=delay), sensors=sensors,
                      actuator=actuator)  # fmt: skip
    Y = np.column_stack([res.extra[f"y{i + 1}"] for i in range(plant.n)])  # what the controller measured
    return res, Y


# -- the Python controller is the run's controller, bit for bit ------------------------------------------


def test_controller_replays_a_sampled_run_bit_for_bit_and_step_equals_run():
    plant = ac.Plant(2, CASE, THETA)
    model = ac.Model(CASE, THETA)
    for law in (ac.laws.SpeedGradient(gamma=120), ac.laws.Huang(q="1")):
        res, Y = _sim(plant, GAINS, law, COS, [0.5, 0.0], 4.0, model=model)
        ctl = ac.Controller(GAINS, law, COS, model=model, ts=1e-3)
        U, TH = ctl.run(res.time, Y)
        assert np.array_equal(U, res.u) and np.array_equal(TH, res.theta_hat)
        ctl.reset(Y[0], 0.0)
        U2 = np.array([ctl.step(t, y) for t, y in zip(res.time, Y)])
        assert np.array_equal(U2, res.u)
        assert np.array_equal(ctl.theta_hat, res.theta_hat[-1])
        assert ctl.samples == res.time.size
        # the law's 3 states, then the adaptation gate's: the held estimate (3) and the flag
        assert ctl.state.size == len(ctl.state_names) == 3 + 3 + 1
        assert ctl.state_names[3:] == ["held1", "held2", "held3", "adapting"]


def test_controller_on_a_realistic_run_truth_noise_encoder_saturation_rate_delay_and_a_robust_law():
    """The truth (Stribeck friction and a spring) is not the model; the encoder is noisy and quantized, the
    velocity a difference; the actuator saturates and is rate-limited; the command is delayed a sample."""
    plant = ac.Plant(2, friction=ac.friction.Stribeck(Fc=0.3, Fs=0.45, vs=0.01, sigma2=0.3), forces=["0.1*x1"])
    model = ac.Model(CASE, THETA)
    law = ac.laws.SpeedGradient(gamma=120, sigma=0.01, projection=([-1, -1, -1], [1, 1, 1]), dead_zone=1e-3)
    act = ac.Actuator(u_max=3.0, rate_max=400.0)
    sens = ac.Sensors(noise=[1e-4, 0.0], seed=4, quantize={"x1": 1e-4}, velocity="difference")
    res, Y = _sim(plant, GAINS, law, COS, [0.5, 0.0], 3.0, ts=2e-3, model=model, substeps=20, delay=True,
                  sensors=sens, actuator=act)  # fmt: skip
    ctl = ac.Controller(GAINS, law, COS, model=model, ts=2e-3, delay=True, actuator=act, velocity="difference")
    U, TH = ctl.run(res.time, Y)
    assert np.array_equal(U, res.u) and np.array_equal(TH, res.theta_hat)
    assert np.abs(U).max() <= 3.0 and np.abs(np.diff(U)).max() <= 400.0 * 2e-3 * (1 + 1e-12)
    assert U[0] == 0.0  # the delay: nothing computed before sample 0
    assert ctl.u_cmd != ctl.u or abs(ctl.u) < 3.0


def test_a_controller_closing_the_loop_in_python_tracks_the_simulation():
    """Controller.step closing the loop around a plant integrated here (RK4, 10 substeps, u held).

    Not bit for bit: this loop's RK4 (NumPy) and the kernel's (generated) round in different places, by
    about 1 ulp of x per substep; the closed loop is contracting, so u_k and theta_hat_k stay within
    1e-12 of the run's (measured: ~1e-15)."""
    plant = ac.Plant(2, CASE, THETA)
    law = ac.laws.SpeedGradient(gamma=120)
    res, _ = _sim(plant, GAINS, law, COS, [0.5, 0.0], 5.0, substeps=10)
    ctl = ac.Controller(GAINS, law, COS, model=plant, ts=1e-3)
    th = np.array(THETA)

    def f(x, u):
        return np.array([x[1], u - th @ np.array([np.sign(x[1]), x[0], x[1]])])

    x, h = np.array([0.5, 0.0]), 1e-4
    U, TH, X = [], [], []
    for k in range(res.time.size):
        X.append(x)
        U.append(ctl.step(k * 1e-3, x))
        TH.append(ctl.theta_hat)
        for _ in range(10):
            k1 = f(x, U[-1])
            k2 = f(x + 0.5 * h * k1, U[-1])
            k3 = f(x + 0.5 * h * k2, U[-1])
            k4 = f(x + h * k3, U[-1])
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.abs(np.array(U) - res.u).max() < 1e-12 * np.abs(res.u).max()
    assert np.abs(np.array(TH) - res.theta_hat).max() < 1e-12
    assert np.abs(np.array(X) - res.x).max() < 1e-12  # the same trajectory


def test_controller_with_the_reference_as_an_input_equals_the_formula():
    law = ac.laws.Huang(q="1")
    plant = ac.Plant(2, CASE, THETA)
    res, Y = _sim(plant, GAINS, law, COS, [0.5, 0.0], 2.0)
    t = res.time
    ref = np.column_stack([np.cos(t), -np.sin(t), -np.cos(t)])
    ctl = ac.Controller(GAINS, law, None, model=plant, ts=1e-3)
    U, TH = ctl.run(t, Y, ref)
    assert np.abs(U - res.u).max() < 1e-12 and np.abs(TH - res.theta_hat).max() < 1e-12
    with pytest.raises(ac.InputError, match=r"give ref=\[x1d, x1d', \.\.\., x1d\^\(2\)\] \(3 values\)"):
        ctl.step(0.0, [0.5, 0.0])


def test_controller_refusals_name_the_field_and_keep_the_state():
    plant = ac.Plant(2, CASE, THETA)
    ctl = ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=plant, ts=1e-3)
    ctl.step(0.0, [0.5, 0.0])
    before = ctl.state
    with pytest.raises(ac.InputError, match=r"y\[1\] = nan at t = 0.001 is not finite") as exc:
        ctl.step(1e-3, [0.5, float("nan")])
    assert exc.value.field == "y" and np.array_equal(ctl.state, before) and ctl.samples == 1
    with pytest.raises(ac.InputError, match="y has 3 values, the controller measures 2"):
        ctl.step(1e-3, [0.5, 0.0, 1.0])
    with pytest.raises(ac.InputError, match=r"Y has shape \(2, 1\), expected \(2, 2\)"):
        ctl.run([0.0, 1e-3], [[0.5], [0.5]])
    with pytest.raises(ac.InputError, match="ref: this controller computes its reference from its formula"):
        ctl.step(1e-3, [0.5, 0.0], ref=[1.0, 0.0, -1.0])
    with pytest.raises(NotApplicable, match="ReferenceModel's states"):
        ac.Controller(GAINS, ac.laws.SpeedGradient(), ac.ReferenceModel("1", poles=[-5, -5]), model=plant, ts=1e-3)
    with pytest.raises(ac.InputError, match="model must be an adaptcomp.Model") as exc:
        ac.Controller(GAINS, ac.laws.SpeedGradient(), COS, model="phi", ts=1e-3)
    assert exc.value.field == "model"
    with pytest.raises(ac.InputError, match="ts must be > 0"):
        ac.Controller(GAINS, ac.laws.SpeedGradient(), COS, model=plant, ts=0.0)
    with pytest.raises(ac.InputError, match="velocity must be one of measured, difference, filtered"):
        ac.Controller(GAINS, ac.laws.SpeedGradient(), COS, model=plant, ts=1e-3, velocity="encoder")


def test_controller_from_a_scenario_takes_its_law_ts_model_and_actuator():
    text = find("yoo-yang-2005").read_text()
    text += "\n[controller]\nts = 0.002\n\n[actuator]\nu_max = 5.0\n"
    sc = loads(text)
    ctl = ac.Controller.from_scenario(sc, "proposed")
    assert ctl.ts == 0.002 and ctl.actuator.u_max == 5.0 and ctl.law.name == "sg"
    res = sc.run(sc.laws[2])
    U, TH = ctl.run(res.time, np.column_stack([res.extra["y1"], res.extra["y2"]]))
    assert np.array_equal(U, res.u) and np.array_equal(TH, res.theta_hat)
    with pytest.raises(ac.InputError, match="no law labelled 'sg'; the laws are: uncompensated, Huang, proposed"):
        ac.Controller.from_scenario(sc, "sg")


def test_controller_from_a_shipped_scenario_s_name_or_a_file(tmp_path):
    by_name = ac.Controller.from_scenario("yoo-yang-2005", "proposed", ts=1e-3)
    path = tmp_path / "s.toml"
    path.write_text(find("yoo-yang-2005").read_text())
    by_path = ac.Controller.from_scenario(str(path), "proposed", ts=1e-3)
    assert by_name.law.name == by_path.law.name == "sg" and by_name.ts == 1e-3
    assert by_name.step(0.0, [0.5, 0.0]) == by_path.step(0.0, [0.5, 0.0])
    with pytest.raises(ac.InputError, match="no such file, nor a shipped scenario"):
        ac.Controller.from_scenario("no-such-scenario", "proposed", ts=1e-3)


def test_controller_time_must_increase_and_a_refusal_changes_nothing():
    """A repeated or earlier t is refused naming t and the previous t; the sample after it runs as if it had not
    been given, and a reset starts the times again (its first sample may be at the reset's t)."""
    plant = ac.Plant(2, CASE, THETA)
    ctl = ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=plant, ts=1e-3)
    ref = ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=120), COS, model=plant, ts=1e-3)
    ctl.reset([0.5, 0.0], 0.0)
    ref.reset([0.5, 0.0], 0.0)
    assert ctl.step(0.0, [0.5, 0.0]) == ref.step(0.0, [0.5, 0.0])
    assert ctl.step(1e-3, [0.5, 0.01]) == ref.step(1e-3, [0.5, 0.01])
    with pytest.raises(ac.InputError, match=r"t = 0.001 is not after the previous sample's t = 0.001") as exc:
        ctl.step(1e-3, [0.5, 0.01])
    assert exc.value.field == "t"
    with pytest.raises(ac.InputError, match=r"t = 0.0005 is not after the previous sample's t = 0.001"):
        ctl.step(5e-4, [0.5, 0.01])
    with pytest.raises(ac.InputError, match=r"t\[1\] = 0.001 is not after t\[0\] = 0.002"):
        ctl.run([2e-3, 1e-3], np.zeros((2, 2)))
    with pytest.raises(ac.InputError, match=r"y has 1 values, the controller measures 2"):
        ctl.step(2e-3, [0.5])  # once broadcast to [0.5, 0.5]
    assert ctl.samples == 2 and np.array_equal(ctl.state, ref.state)
    U, _ = ctl.run([2e-3, 3e-3], [[0.5, 0.02], [0.5, 0.03]])
    assert U.tolist() == [ref.step(2e-3, [0.5, 0.02]), ref.step(3e-3, [0.5, 0.03])]
    with pytest.raises(ac.InputError, match=r"t = 0.003 is not after the previous sample's t = 0.003"):
        ctl.step(3e-3, [0.5, 0.03])  # run's last sample counts
    ctl.reset([0.5, 0.0], 0.0)  # a new start: its first sample at the reset's t
    ref.reset([0.5, 0.0], 0.0)
    assert ctl.step(0.0, [0.5, 0.0]) == ref.step(0, [0.5, 0.0])  # an integer time is a time
    assert ctl.step(np.float64(1e-3), np.array([0.5, 0.01])) == ref.step(1e-3, (0.5, 0.01))


# -- the exported C ------------------------------------------------------------------------------------


def _example(folder, prefix="fc_", optimize=True):
    """Build example_main.c with the strict flags, run it, and read its table (t, u, theta_hat)."""
    exe = folder / "example"
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"] + (["-O2"] if optimize else [])
    subprocess.run([CC, *flags, "-o", str(exe), str(folder / "example_main.c"), str(folder / f"{prefix}controller.c"),
                    "-lm"], check=True)  # fmt: skip
    return np.loadtxt(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines())


def _compile(tmp_path, ex, name="lib"):
    ex.write(tmp_path)
    lib = tmp_path / f"{name}.so"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-o",
                    str(lib), str(tmp_path / f"{ex.prefix}controller.c"), "-lm"], check=True)  # fmt: skip
    return ctypes.CDLL(str(lib))


def _drive(lib, ex, T, Y, tune=None):
    """The C controller over the samples of a log, through ctypes: U and Theta_hat."""
    Params, State = ctypes_structs(ex)
    real = ctypes.c_float if ex.precision == "float" else ctypes.c_double
    p, s = Params(), State()
    P = ex.prefix
    getattr(lib, f"{P}default_params")(ctypes.byref(p))
    for name, values in (tune or {}).items():
        getattr(p, name)[:] = values
    reset, step = getattr(lib, f"{P}reset"), getattr(lib, f"{P}step")
    vp = ctypes.c_void_p
    reset.argtypes = [vp, vp, real, vp, vp]
    step.argtypes = [vp, vp, real, vp, vp, vp]
    y, u = (real * ex.n)(), real()
    U, TH = np.empty(T.size), np.empty((T.size, ex.r))
    for i, t in enumerate(T):
        y[:] = Y[i].tolist()
        if i == 0:
            assert reset(ctypes.byref(s), ctypes.byref(p), t, y, None) == 0
        assert step(ctypes.byref(s), ctypes.byref(p), t, y, None, ctypes.byref(u)) == 0
        U[i], TH[i] = u.value, list(s.theta_hat)
    return U, TH


COULOMB = ac.Plant(2, ["sign(x2)"], [0.3])
EVERY_LAW = [
    ("none", ac.laws.NoCompensation(), COULOMB),
    ("gradient", ac.laws.Gradient(gamma=10.0), COULOMB),
    ("sg", ac.laws.SpeedGradient(gamma=120.0), ac.Plant(2, CASE, THETA)),
    ("huang", ac.laws.Huang(q="1"), ac.Plant(2, CASE, THETA)),
    ("friedland_park", ac.laws.FriedlandPark(alpha=1.0, mu=2.0), COULOMB),
    ("yazdizadeh_khorasani", ac.laws.YazdizadehKhorasani(g="v", k_max=10.0), COULOMB),
    ("liao_chien", ac.laws.LiaoChien(g="v", k_min=0.5, k_max=10.0), COULOMB),
]


@needs_cc
@pytest.mark.parametrize("name,law,plant", EVERY_LAW, ids=[e[0] for e in EVERY_LAW])
def test_exported_c_equals_the_run_for_every_law(tmp_path, name, law, plant):
    res, Y = _sim(plant, GAINS, law, COS, [0.5, 0.0], 2.0)
    ex = export_c(GAINS, law, COS, model=plant, ts=1e-3)
    U, TH = _drive(_compile(tmp_path, ex), ex, res.time, Y)
    scale = max(1.0, np.abs(res.u).max())
    assert np.abs(U - res.u).max() <= 1e-12 * scale
    assert np.abs(TH - res.theta_hat).max() <= 1e-12 * max(1.0, np.abs(res.theta_hat).max())


@needs_cc
def test_exported_c_of_a_third_order_plant_with_a_robust_law_and_a_filtered_velocity(tmp_path):
    control = ac.LinearizingControl(poles=[-2, -3, -4])
    plant = ac.Plant(3, ["sign(x3)", "x1*x2", "sin(x1)"], [0.3, 0.2, 0.5])
    law = ac.laws.Huang(q="1", e_mod=0.01, projection=([-2, -2, -2], [2, 2, 2]))
    ref = ac.Reference("sin(t)")
    sens = ac.Sensors(velocity="filtered", tau=5e-3)
    res, Y = _sim(plant, control, law, ref, [0.2, 0.0, 0.0], 3.0, substeps=4, sensors=sens,
                  actuator=ac.Actuator(u_max=20.0))  # fmt: skip
    ex = export_c(control, law, ref, model=plant, ts=1e-3, velocity="filtered", tau=5e-3,
                  actuator=ac.Actuator(u_max=20.0))  # fmt: skip
    U, TH = _drive(_compile(tmp_path, ex), ex, res.time, Y)
    assert np.abs(U - res.u).max() <= 1e-12 * np.abs(res.u).max()
    assert np.abs(TH - res.theta_hat).max() <= 1e-12 * max(1.0, np.abs(res.theta_hat).max())


@needs_cc
def test_exported_c_parameters_are_tuned_at_run_time(tmp_path):
    """Gamma and theta_hat0 changed in the parameter struct give the controller designed with them."""
    plant = ac.Plant(2, CASE, THETA)
    res, Y = _sim(plant, GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, [0.5, 0.0], 1.0)
    ex = export_c(GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, model=plant, ts=1e-3)
    lib = _compile(tmp_path, ex)
    tuned = ac.Controller(GAINS, ac.laws.SpeedGradient(gamma=[60.0, 30.0, 90.0], theta_hat0=[0.1, 0.0, 0.2]), COS,
                          model=plant, ts=1e-3)  # fmt: skip
    U_py, TH_py = tuned.run(res.time, Y)
    U, TH = _drive(lib, ex, res.time, Y, tune={"law_Gamma": [60.0, 30.0, 90.0], "law_theta_hat0": [0.1, 0.0, 0.2]})
    assert np.abs(U - U_py).max() <= 1e-12 * np.abs(U_py).max() and np.abs(TH - TH_py).max() <= 1e-12
    assert np.abs(TH - res.theta_hat).max() > 1e-2  # and the tuning changed something


@needs_cc
def test_example_main_compiles_strictly_closes_the_loop_and_float_stays_close(tmp_path):
    """example_main.c (the case study's plant around the exported sg controller) compiles with
    -std=c99 -Wall -Wextra -Werror -pedantic and prints the simulation's theta_hat; in float the
    deviation over the 10 s of the case study is bounded (measured: |du| ~ 4e-6, |dtheta_hat| ~ 1e-6)."""
    sc = load(find("yoo-yang-2005"))
    out = {}
    for precision in ("double", "float"):
        d = tmp_path / precision
        export_scenario(sc, "proposed", ts=1e-3, precision=precision, prefix="drv_").write(d)
        out[precision] = _example(d, "drv_")
    dbl, flt = out["double"], out["float"]
    assert dbl.shape == (101, 5) and dbl[-1, 0] == 10.0
    res, _ = _sim(sc.plant, sc.control, sc.laws[2].law, sc.reference, sc.x0, 10.0)
    assert np.abs(dbl[-1, 2:] - res.theta_hat[-1]).max() < 1e-9  # the C loop is the simulated loop
    assert np.abs(dbl[:, 1] - res.u[::100]).max() < 1e-9
    du, dth = np.abs(flt[:, 1] - dbl[:, 1]).max(), np.abs(flt[:, 2:] - dbl[:, 2:]).max()
    print(f"float vs double over the case study: max |du| = {du:.2e}, max |dtheta_hat| = {dth:.2e}", file=sys.stderr)
    assert du < 1e-3 and dth < 1e-3


@needs_cc
def test_exported_reference_input_mode_and_prefix(tmp_path):
    sc = load(find("yoo-yang-2005"))
    ex = export_scenario(sc, "Huang", ts=1e-3, reference="input", prefix="hw_")
    assert "hw_reference" not in ex.files["hw_controller.h"] and "never NULL" in ex.files["hw_controller.h"]
    ex.write(tmp_path)
    data = _example(tmp_path, "hw_", optimize=False)
    res, _ = _sim(sc.plant, sc.control, sc.laws[1].law, sc.reference, sc.x0, 10.0)
    assert np.abs(data[-1, 2:] - res.theta_hat[-1]).max() < 1e-9


def test_the_c_is_printed_by_sympy_and_names_its_layout():
    plant = ac.Plant(2, CASE, THETA)
    ex = export_c(GAINS, ac.laws.SpeedGradient(gamma=120.0), COS, model=plant, ts=1e-3, precision="float")
    h, c = ex.files["fc_controller.h"], ex.files["fc_controller.c"]
    assert "typedef float fc_real;" in h and "fc_real law_Gamma[3];" in h and "int_phi_s1" in h
    # the reference in double at the controller's double clock, the rest in float
    assert "rb[0] = (fc_real)(cos(t));" in c and "void fc_reference(const fc_params *p, double t, fc_real *rb)" in c
    assert "copysignf(1.0F, x2)" in c and "p->law_Gamma[0] = 120.0F;" in c
    assert "malloc" not in c and "static fc_real" not in c and "#include <math.h>" in c
    # adapt: the adaptation gate's switch (its re-seat divides by the diagonal Gamma: no Gamma^-1 to keep in step)
    assert [f for f, *_ in ex.params] == [
        "k",
        "P",
        "law_theta_hat0",
        "law_Gamma",
        "law_Gamma_P",
        "adapt",
        "ts",
    ]


def test_export_command_refuses_bad_requests_with_exit_2(tmp_path, capsys):
    from adaptcomp.cli import main

    base = ["export", "yoo-yang-2005", "--out", str(tmp_path / "x")]
    cases = [
        (["--law", "nope", "--ts", "1e-3"], "--law: .*no law labelled 'nope'; the laws are: uncompensated, Huang, "),
        (["--law", "proposed", "--ts", "3e-3"], "--ts: Ts = 0.003 does not divide the scenario's span"),
        (["--law", "proposed"], "--ts: .*has no \\[controller\\] ts"),
        (["--law", "proposed", "--ts", "-1"], "ts must be > 0"),
        (["--ts", "1e-3"], "the scenario has 3 laws; choose one with --law"),
        (["--law", "proposed", "--ts", "1e-3", "--prefix", "a-b"], "--prefix: prefix must be a C identifier"),
        (
            ["--law", "proposed", "--ts", "1e-3", "--prefix", "a" * 300],
            "--prefix: prefix is 300 characters long; .*at most 64",
        ),  # fmt: skip
    ]
    for extra, message in cases:
        assert main(base + extra) == 2
        assert __import__("re").search(message, capsys.readouterr().err), message
    (tmp_path / "file").write_text("")
    assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--out", str(tmp_path / "file")]) == 2
    assert "is a file; give a folder" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # nothing written for a refusal
    assert main(base + ["--law", "proposed", "--ts", "1e-3"]) == 0
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == ["README.md", "example_main.c", "fc_controller.c",
                                                                  "fc_controller.h"]  # fmt: skip


LUGRE = lugre_servo(sigma0=1e5, sigma1=316.2, t_end=1.0, substeps=1000, u_max=3.0, sensors='velocity = "difference"')


@needs_cc
def test_example_main_of_a_lugre_truth_is_the_simulated_loop(tmp_path):
    """The example's plant is the scenario's truth (LuGre's bristle state, a spring), integrated by its
    1,000 RK4 substeps per sample; the controller (the paper's model, velocity from the difference,
    |u| <= 3) closes the loop exactly as the sampled-data run does."""
    sc = loads(LUGRE)
    export_scenario(sc, "proposed").write(tmp_path)
    data = _example(tmp_path)
    res = sc.run(sc.laws[0])
    assert np.abs(data[:, 1] - res.u[::10]).max() < 1e-9
    assert np.abs(data[-1, 2:] - res.theta_hat[-1]).max() < 1e-9
    assert np.abs(res.u).max() == 3.0  # the saturation is active in this run


def test_the_controller_docstring_example_holds():
    import doctest

    import adaptcomp.deploy.controller

    assert doctest.testmod(adaptcomp.deploy.controller).failed == 0
