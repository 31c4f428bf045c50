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
