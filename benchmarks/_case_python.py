"""The case study with the sg law written as plain Python over NumPy, as a user of scipy or
python-control would write it (docs/math.md): y = [x1, x2, z1, z2, z3]."""

import numpy as np

P = np.array([[1.35, 0.05], [0.05, 0.11]])
K = np.array([10.0, 5.0])
THETA = np.array([0.3, 0.1, 0.3])
GAMMA = 120.0
Y0 = np.array([0.5, 0.0, 0.0, 0.0, 0.0])


def f(t, y):
    x, z = y[:2], y[2:]
    e = x - np.array([np.cos(t), -np.sin(t)])
    s = P[1] @ e
    phi = np.array([np.sign(x[1]), x[0], x[1]])
    th = -phi * s - GAMMA * z
    u = -np.cos(t) - K @ e + th @ phi
    return np.concatenate([[x[1], u - THETA @ phi], phi * s])


def rk4(dt=1e-3, nsteps=10000):
    y = Y0.copy()
    out = np.empty((nsteps + 1, 5))
    out[0] = y
    for i in range(nsteps):
        t = i * dt
        k1 = f(t, y)
        k2 = f(t + dt / 2, y + dt / 2 * k1)
        k3 = f(t + dt / 2, y + dt / 2 * k2)
        k4 = f(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = y
    return out
