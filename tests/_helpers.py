import math

import numpy as np


def crossings(x):
    """How many times a recorded signal changes sign."""
    s = np.sign(x)
    s = s[s != 0]
    return int(np.sum(s[1:] != s[:-1]))


def numpy_rk4(f, y0, dt, nsteps):
    """The classical RK4 written out in NumPy: the independent reference of the engine tests."""
    y = np.array(y0, dtype=float)
    out = [y.copy()]
    for i in range(nsteps):
        t = i * dt
        k1 = f(t, y)
        k2 = f(t + dt / 2, y + dt / 2 * k1)
        k3 = f(t + dt / 2, y + dt / 2 * k2)
        k4 = f(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y.copy())
    return np.array(out)


def case_scenario(name: str, rest: str) -> str:
    """A scenario file of the paper's case study (its plant, reference and gains), named ``name``, with the
    sections of ``rest`` after them ([simulation], [controller], [[laws]], ...)."""
    return f"""
name = "{name}"
[plant]
order = 2
basis = ["sign(x2)", "x1", "x2"]
theta = [0.3, 0.1, 0.3]
x0 = [0.5, 0.0]
[reference]
x1d = "cos(t)"
[control]
gains = [10.0, 5.0]
{rest.strip()}
"""


Q4096 = 2 * math.pi / 4096  # the quantum of a 4096-count encoder on x1 [rad]


def encoder_text(tau: float = 5e-4, t_end: float = 4.0, extra: str = "") -> str:
    """The paper's case study on a 4096-count encoder at 1 kHz, a filtered difference velocity and |u| <= 5."""
    from adaptcomp.files.scenario import packaged

    text = packaged("yoo-yang-2005").read_text()
    parts = (f"[controller]\nts = 0.001\nsubsteps = 1\n\n[sensors]\nquantize = {{x1 = {Q4096!r}}}\n"
             f'velocity = "filtered"\ntau = {tau!r}\n\n[actuator]\nu_max = 5.0\n\n[metrics]\n{extra}')  # fmt: skip
    text = text.replace("[metrics]\n", parts).replace("t_end = 10.0", f"t_end = {t_end!r}")
    return text.replace('name = "yoo-yang-2005"', 'name = "encoder-4096"')


def encoder_runs():
    """The encoder loop of :func:`encoder_text` run once per law: (the scenario, {label: result})."""
    import warnings

    import adaptcomp as ac
    from adaptcomp.files.scenario import loads

    sc = loads(encoder_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ac.SaturationWarning)  # the loop is the warning's own case
        results = {spec.label: sc.run(spec) for spec in sc.laws}
    return sc, results


STRICT_C = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]


def compile_export(folder, ex, extra_sources=()):
    """An export written into ``folder`` and compiled strictly into a shared library, with the argument types of
    the controller's calls set: (the library, its params, its state, its real type)."""
    import ctypes
    import shutil
    import subprocess

    from adaptcomp.deploy.export import ctypes_structs

    ex.write(folder)
    lib = folder / f"{ex.prefix}lib.so"
    sources = [str(folder / f"{ex.prefix}controller.c"), *(str(folder / s) for s in extra_sources)]
    subprocess.run([shutil.which("cc"), *STRICT_C, "-shared", "-fPIC", "-o", str(lib), *sources, "-lm"], check=True)
    c = ctypes.CDLL(str(lib))
    real = ctypes.c_float if ex.precision == "float" else ctypes.c_double
    vp, P = ctypes.c_void_p, ex.prefix
    for name, args in (("reset", [vp, vp, real, vp, vp]), ("step", [vp, vp, real, vp, vp, vp]),
                       ("reset_bumpless", [vp, vp, real, vp, vp, vp, vp]), ("set_gains", [vp, vp]),
                       ("state_save", [vp, vp, ctypes.c_uint]), ("state_load", [vp, vp, ctypes.c_uint]),
                       ("time", [vp])):  # fmt: skip
        fn = getattr(c, P + name, None)
        if fn is not None:
            fn.argtypes = args
    getattr(c, P + "state_save").restype = ctypes.c_uint  # getattr: CDLL[name] would be a new, bare function
    getattr(c, P + "time").restype = ctypes.c_double
    Params, State = ctypes_structs(ex)
    p = Params()
    getattr(c, P + "default_params")(ctypes.byref(p))
    return c, p, State, real


def drive_export(c, p, s, T, Y, real, prefix="fc_"):
    """The compiled controller over the samples T, Y from its state s (reset already): the applied u of each."""
    import ctypes

    import numpy as np

    u, y, out = real(), (real * Y.shape[1])(), []
    step = getattr(c, prefix + "step")
    for t, row in zip(T, Y):
        y[:] = row.tolist()
        assert step(ctypes.byref(s), ctypes.byref(p), t, y, None, ctypes.byref(u)) == 0
        out.append(u.value)
    return np.array(out)


SG_LAW = '[[laws]]\nlaw = "sg"\nlabel = "proposed"\ngamma = 120.0\n'


def lugre_servo(*, sigma0: float, sigma1: float, t_end: float, substeps: int, u_max: float, sensors: str,
                laws: str = SG_LAW, name: str = "lugre-drive") -> str:  # fmt: skip
    """A servo's scenario: a LuGre truth with a spring behind the paper's model, a 1 kHz controller, |u| <= u_max."""
    return f"""
name = "{name}"
[plant]
order = 2
forces = ["0.1*x1"]
x0 = [0.5, 0.0]
[plant.friction]
model = "lugre"
sigma0 = {sigma0!r}
sigma1 = {sigma1!r}
sigma2 = 0.3
Fc = 0.3
Fs = 0.45
vs = 0.01
[model]
basis = ["sign(x2)", "x1", "x2"]
nominal = [0.3, 0.1, 0.3]
[reference]
x1d = "cos(t)"
[control]
gains = [10.0, 5.0]
[simulation]
t_end = {t_end!r}
[controller]
ts = 0.001
substeps = {substeps}
[actuator]
u_max = {u_max!r}
[sensors]
{sensors}
{laws}"""
