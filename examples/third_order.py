"""Any order, any basis: a third-order plant with a nonlinear basis and Huang's law with a state-dependent q.

Huang's g_i are derived for you; `adaptcomp check` prints them for a scenario file.
"""

import adaptcomp as ac
from adaptcomp.kernel.loop import assemble

plant = ac.Plant(order=3, basis=["sign(x3)", "x1*x3", "tanh(x2)"], theta=[0.2, -0.5, 1.0])
control = ac.LinearizingControl(poles=[-2, -2.5, -3])
ref = ac.Reference("a*sin(w*t)", constants={"a": 0.5, "w": 1.5})
law = ac.laws.Huang(q="1 + x1**2")

for name, value in assemble(plant, control, law, ref).equations.derived.items():
    print(f"{name} = {value}")
res = ac.simulate(plant, control, law, ref, x0=[0.0, 0.0, 0.0], t_end=20, dt=1e-3, record_every=10)
print(res.metrics(after=10))
