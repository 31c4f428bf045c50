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
