"""The paper's case study from Python: the three runs and their metrics."""

import adaptcomp as ac

plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
control = ac.LinearizingControl(gains=[10, 5])
ref = ac.Reference("cos(t)")
for law in (ac.laws.NoCompensation(), ac.laws.Huang(q="1"), ac.laws.SpeedGradient(gamma=120)):
    res = ac.simulate(plant, control, law, ref, x0=[0.5, 0.0], t_end=10, dt=1e-3)
    m = res.metrics(after=1.5)
    print(
        f"{law.name:8s} IAE e1 {m['iae_e1']:.4f}  max|e1| after 1.5 s {m['max_abs_e1_after']:.4f}  "
        f"|theta_tilde(10)| {m['theta_tilde_final_norm']:.4f}"
    )
