"""Hostile calls of the Python API: (name, the call, the field its InputError must name)."""

from __future__ import annotations

import numpy as np

import adaptcomp as ac
from adaptcomp.deploy.export import export_c

BASIS = ["sign(x2)", "x1", "x2"]
PLANT = ac.Plant(2, BASIS, [0.3, 0.1, 0.3])
K = ac.LinearizingControl(gains=[10, 5])
REF = ac.Reference("cos(t)")


def controller(steps: int = 0):
    """The case study's controller at 1 kHz, after ``steps`` samples of a still measurement."""
    ctl = ac.Controller(K, ac.laws.SpeedGradient(gamma=120), REF, model=ac.Model(BASIS, [0.3, 0.1, 0.3]), ts=1e-3)
    for k in range(steps):
        ctl.step(k * 1e-3, [0.5, 0.0])
    return ctl


def build(**kw):
    from adaptcomp.files.scenario import Scenario

    args = dict(plant=PLANT, control=K, laws=[ac.laws.SpeedGradient()], reference=REF, x0=[0.5, 0.0], t_end=0.1)
    args.update(kw)
    return Scenario.build(**args)


def run(**kw):
    args = dict(plant=PLANT, control=K, law=ac.laws.SpeedGradient(), reference=REF, x0=[0.5, 0.0], t_end=0.1)
    args.update(kw)
    return ac.simulate(**args)


CALLS = {
    # Plant
    "Plant order text": (lambda: ac.Plant("2", BASIS, [0.3, 0.1, 0.3]), "order"),
    "Plant order float": (lambda: ac.Plant(2.0, BASIS, [0.3, 0.1, 0.3]), "order"),
    "Plant order numpy bool": (lambda: ac.Plant(np.bool_(True), BASIS, [0.3, 0.1, 0.3]), "order"),
    "Plant order huge": (lambda: ac.Plant(10**9, BASIS, [0.3, 0.1, 0.3]), "order"),
    "Plant basis None": (lambda: ac.Plant(2, None, [0.3]), "basis"),
    "Plant basis dict": (lambda: ac.Plant(2, {"a": "x1"}, [0.3]), "basis"),
    "Plant basis bytes formula": (lambda: ac.Plant(2, [b"x1"], [0.3]), "basis[0]"),
    "Plant theta complex array": (lambda: ac.Plant(2, BASIS, np.array([0.3 + 1j, 0.1, 0.3])), "theta"),
    "Plant theta complex element": (lambda: ac.Plant(2, BASIS, [0.3 + 1j, 0.1, 0.3]), "theta[0]"),
    "Plant theta bool array": (lambda: ac.Plant(2, BASIS, np.array([True, False, True])), "theta"),
    "Plant theta string array": (lambda: ac.Plant(2, BASIS, np.array(["0.3", "0.1", "0.3"])), "theta"),
    "Plant theta object array": (lambda: ac.Plant(2, BASIS, np.array([0.3, "a", 0.3], dtype=object)), "theta[1]"),
    "Plant theta None": (lambda: ac.Plant(2, BASIS, None), "theta"),
    "Plant theta 2-d": (lambda: ac.Plant(2, BASIS, np.ones((3, 1))), "theta"),
    "Plant constants set": (lambda: ac.Plant(2, ["a*x1"], [0.3], constants={"a"}), "constants"),
    "Plant constant complex": (lambda: ac.Plant(2, ["a*x1"], [0.3], constants={"a": 1j}), "constants.a"),
    "Plant forces dict": (lambda: ac.Plant(2, BASIS, [0.3, 0.1, 0.3], forces={"f": "x1"}), "forces"),
    "Plant with_theta text": (lambda: PLANT.with_theta(["a", 0, 0]), "theta[0]"),
    # Reference
    "Reference number": (lambda: ac.Reference(1.0), "x1d"),
    "Reference None": (lambda: ac.Reference(None), "x1d"),
    "Reference tower": (lambda: ac.Reference("2**2**2**2**2"), "x1d"),
    "Reference complex": (lambda: ac.Reference("log(-t - 1)").check_span(0, 1, 2), "x1d"),
    "Reference constants list": (lambda: ac.Reference("a*t", constants=[1]), "constants"),
    # control
    "gains bool array": (lambda: ac.LinearizingControl(gains=np.array([True, True])), "gains"),
    "gains complex": (lambda: ac.LinearizingControl(gains=[10 + 1j, 5]), "gains[0]"),
    "gains None element": (lambda: ac.LinearizingControl(gains=[None, 5]), "gains[0]"),
    "gains marginal": (lambda: ac.LinearizingControl(gains=[1e-9, 1e-9]), "gains"),
    "gains numpy text": (lambda: ac.LinearizingControl(gains=np.array(["10", "5"])), "gains"),
    "poles None": (lambda: ac.LinearizingControl(poles=[None, -1]), "poles"),
    "poles text": (lambda: ac.LinearizingControl(poles="-1,-2"), "poles"),
    "Q bool": (lambda: ac.LinearizingControl(gains=[10, 5], Q=np.eye(2, dtype=bool)), "Q"),
    "Q complex": (lambda: ac.LinearizingControl(gains=[10, 5], Q=np.eye(2) * (1 + 1j)), "Q"),
    "Q ragged": (lambda: ac.LinearizingControl(gains=[10, 5], Q=[[1, 0], [0]]), "Q"),
    # laws
    "sg gamma bool": (lambda: ac.laws.SpeedGradient(gamma=True), "gamma"),
    "sg gamma complex": (lambda: ac.laws.SpeedGradient(gamma=1j), "gamma"),
    "sg gamma bool array": (lambda: ac.laws.SpeedGradient(gamma=np.array([True, True, True])), "gamma"),
    "sg gamma subnormal": (lambda: ac.laws.SpeedGradient(gamma=1e-320), "gamma"),
    "sg gamma singular matrix": (lambda: ac.laws.SpeedGradient(gamma=np.diag([1.0, 1.0, 1e-300])), "gamma"),
    "sg gamma_p text list": (lambda: ac.laws.SpeedGradient(gamma_p=["1", 1, 1]), "gamma_p[0]"),
    "sg theta_hat0 complex": (lambda: ac.laws.SpeedGradient(theta_hat0=[1j, 0, 0]), "theta_hat0[0]"),
    "sg theta_hat0 bools": (lambda: ac.laws.SpeedGradient(theta_hat0=np.zeros(3, dtype=bool)), "theta_hat0"),
    "gradient gamma list of text": (lambda: ac.laws.Gradient(gamma=["1"]), "gamma[0]"),
    "huang q bytes": (lambda: ac.laws.Huang(q=b"1"), "q"),
    "huang q tower": (lambda: ac.laws.Huang(q="9**9**9"), "q"),
    "huang q negative at origin": (lambda: run(law=ac.laws.Huang(q="x1**2 + x2**2 - 1e-6")), "q"),
    # simulate
    "simulate t_end inf": (lambda: run(t_end=float("inf")), "t_end"),
    "simulate t_end numpy nan": (lambda: run(t_end=np.float64("nan")), "t_end"),
    "simulate t_end text": (lambda: run(t_end="1"), "t_end"),
    "simulate dt tiny": (lambda: run(dt=1e-14), "record_every"),
    "simulate huge record_every": (lambda: run(record_every=2**70), "record_every"),
    "simulate record_every float": (lambda: run(record_every=2.0), "record_every"),
    "simulate memory limit": (lambda: run(t_end=1000.0, dt=1e-4, memory_limit_mb=10), "record_every"),
    "simulate x0 inf": (lambda: run(x0=[float("inf"), 0.0]), "x0"),
    "simulate x0 complex": (lambda: run(x0=[0.5j, 0.0]), "x0[0]"),
    "simulate x0 beyond the bound": (lambda: run(x0=[2e6, 0.0]), "x0"),
    "simulate x0 length": (lambda: run(x0=[0.5]), "x0"),
    "simulate method": (lambda: run(method="dopri5"), "method"),
    "simulate on_divergence": (lambda: run(on_divergence="ignore"), "on_divergence"),
    "simulate reference log(t)": (lambda: run(reference=ac.Reference("log(t)")), "x1d"),
    "simulate bound nan": (lambda: run(bound=float("nan")), "bound"),
    "metrics after text": (lambda: run().metrics(after="x"), "after"),
    "metrics unknown option": (lambda: run().metrics(tolerance=1), "tolerance"),
    "save suffix": (lambda: run().save("/tmp/x.json"), "path"),
    # realism (docs/realism.md) and robust settings (docs/robust.md)
    "Sampled ts text": (lambda: ac.Sampled(ts="1e-3"), "ts"),
    "Sampled substeps float": (lambda: ac.Sampled(ts=1e-3, substeps=2.0), "substeps"),
    "Sampled delay number": (lambda: ac.Sampled(ts=1e-3, delay=1), "delay"),
    "Sensors noise NaN": (lambda: ac.Sensors(noise=[0.0, float("nan")]), "noise"),
    "Sensors noise negative": (lambda: ac.Sensors(noise=[0.0, -1e-3]), "noise"),
    "Sensors seed float": (lambda: ac.Sensors(seed=1.5), "seed"),
    "Sensors seed huge": (lambda: ac.Sensors(seed=2**60), "seed"),
    "Sensors quantize a list": (lambda: ac.Sensors(quantize=[1e-4]), "quantize"),
    "Sensors quantize channel y1": (lambda: ac.Sensors(quantize={"y1": 1e-4}), "quantize"),
    "Sensors filtered without tau": (lambda: ac.Sensors(velocity="filtered"), "tau"),
    "Actuator u_max negative": (lambda: ac.Actuator(u_max=-1.0), "u_max"),
    "Actuator rate inf": (lambda: ac.Actuator(rate_max=float("inf")), "rate_max"),
    "LuGre sigma0 zero": (
        lambda: ac.friction.LuGre(sigma0=0.0, sigma1=1.0, sigma2=0.0, Fc=0.3, Fs=0.4, vs=0.01),
        "sigma0",
    ),
    "Stribeck vs zero": (lambda: ac.friction.Stribeck(Fc=0.3, Fs=0.4, vs=0.0), "vs"),
    "Karnopp dv text": (lambda: ac.friction.Karnopp(Fc=0.3, Fs=0.4, dv="1e-4"), "dv"),
    "Plant b text": (lambda: ac.Plant(2, BASIS, [0.3, 0.1, 0.3], b="1"), "b"),
    "Plant disturbance unknown name": (lambda: ac.Plant(2, BASIS, [0.3, 0.1, 0.3], disturbance="q*t"), "disturbance"),
    "Plant friction a text": (lambda: ac.Plant(2, friction="lugre"), "friction"),
    "Model nominal too short": (lambda: ac.Model(BASIS, [0.3]), "nominal"),
    "simulate sensors without controller": (lambda: run(sensors=ac.Sensors(noise=[0.0, 1e-3])), "sensors"),
    "simulate ts not dividing": (lambda: run(controller=ac.Sampled(ts=0.03)), "controller.ts"),
    "simulate controller a number": (lambda: run(controller=1e-3), "controller"),
    "simulate sampled euler": (lambda: run(controller=ac.Sampled(ts=1e-3), method="euler"), "method"),
    "simulate no basis and no model": (lambda: run(plant=ac.Plant(2, friction=ac.friction.Coulomb(0.3))), "model"),
    "sg sigma NaN": (lambda: ac.laws.SpeedGradient(sigma=float("nan")), "sigma"),
    "gradient projection text": (lambda: ac.laws.Gradient(projection="0,1"), "projection"),
    "huang dead zone negative": (lambda: ac.laws.Huang(dead_zone=-1.0), "dead_zone"),
    "friedland_park sigma": (lambda: ac.laws.FriedlandPark(sigma=0.1), "sigma"),
    "friedland_park unknown setting": (lambda: ac.laws.FriedlandPark(alpha=1.0, gamma=2.0), "gamma"),
    "sg misspelt setting": (lambda: ac.laws.SpeedGradient(gama=120), "gama"),
    # Controller: a measurement of the wrong length or kind, a time out of order, is refused
    "Controller step short after the first": (lambda: controller(1).step(1e-3, [0.5]), "y"),
    "Controller step short array": (lambda: controller(1).step(1e-3, np.array([0.5])), "y"),
    "Controller step long": (lambda: controller(1).step(1e-3, [0.5, 0.0, 0.0]), "y"),
    "Controller step booleans": (lambda: controller(1).step(1e-3, [True, False]), "y[0]"),
    "Controller step boolean array": (lambda: controller(1).step(1e-3, np.array([True, False])), "y"),
    "Controller first step booleans": (lambda: controller().step(0.0, [True, 0.0]), "y[0]"),
    "Controller step text": (lambda: controller(1).step(1e-3, ["0.5", "0"]), "y[0]"),
    "Controller reset short": (lambda: controller().reset([0.5]), "y"),
    "Controller reset booleans": (lambda: controller().reset(np.array([True, False])), "y"),
    "Controller run booleans": (lambda: controller().run([0.0, 1e-3], np.ones((2, 2), dtype=bool)), "Y"),
    "Controller run short rows": (lambda: controller(1).run([1e-3, 2e-3], [[0.5], [0.5]]), "Y"),
    "Controller step t repeated": (lambda: controller(2).step(1e-3, [0.5, 0.0]), "t"),
    "Controller step t backwards": (lambda: controller(3).step(1e-3, [0.5, 0.0]), "t"),
    "Controller step before the reset": (lambda: controller().reset([0.5, 0.0], t=1.0).step(0.5, [0.5, 0.0]), "t"),
    "Controller step t text": (lambda: controller().step("0.1", [0.5, 0.0]), "t"),
    "Controller step t text later": (lambda: controller(1).step("0.1", [0.5, 0.0]), "t"),
    "Controller step t nan": (lambda: controller(1).step(float("nan"), [0.5, 0.0]), "t"),
    "Controller step t inf": (lambda: controller(1).step(float("inf"), [0.5, 0.0]), "t"),
    "Controller step t boolean": (lambda: controller(1).step(True, [0.5, 0.0]), "t"),
    "Controller reset t nan": (lambda: controller().reset([0.5, 0.0], t=float("nan")), "t"),
    "Controller reset t text": (lambda: controller().reset([0.5, 0.0], t="0"), "t"),
    "Controller run t repeated": (lambda: controller().run([0.0, 0.0], [[0.5, 0.0], [0.5, 0.0]]), "t"),
    "Controller run t backwards": (lambda: controller().run([0.0, 2e-3, 1e-3], np.zeros((3, 2))), "t"),
    "Controller run before the last step": (lambda: controller(2).run([0.0, 5e-3], np.zeros((2, 2))), "t"),
    "Controller from_scenario a number": (lambda: ac.Controller.from_scenario(42), "scenario"),
    "Controller from_scenario law a number": (lambda: ac.Controller.from_scenario("yoo-yang-2005", 1), "law"),
    # the disturbance is a function of t alone, finite on the span of the run
    "Plant disturbance of the state": (lambda: ac.Plant(2, BASIS, [0.3, 0.1, 0.3], disturbance="x1"), "disturbance"),
    "simulate disturbance log(t - 1)": (
        lambda: run(plant=ac.Plant(2, BASIS, [0.3, 0.1, 0.3], disturbance="log(t - 1)")),
        "disturbance",
    ),
    "simulate disturbance pole": (
        lambda: run(plant=ac.Plant(2, BASIS, [0.3, 0.1, 0.3], disturbance="1/(t - 0.05)")),
        "disturbance",
    ),
    "Model nominal boolean": (lambda: ac.Model(["x1"], [True]), "nominal[0]"),
    "Model nominal text": (lambda: ac.Model(BASIS, [0.3, "a", 0.3]), "nominal[1]"),
    "metrics after before t0": (lambda: run().metrics(after=-1), "after"),
    "metrics window reversed": (lambda: run().metrics(window_start=0.08, window_end=0.02), "window_start"),
    # Scenario.build: validated as a file is; a name or label that would not name a file is refused
    "build label NUL": (lambda: build(laws={"a\x00b": ac.laws.SpeedGradient()}), "laws[0].label"),
    "build label a path": (lambda: build(laws={"../x": ac.laws.SpeedGradient()}), "laws[0].label"),
    "build name a path": (lambda: build(name="../x"), "name"),
    "build name a number": (lambda: build(name=1), "name"),
    "build plant text": (lambda: build(plant="p"), "plant"),
    "build control a list": (lambda: build(control=[10, 5]), "control"),
    "build reference a number": (lambda: build(reference=1.0), "reference"),
    "build reference bad formula": (lambda: build(reference="cos(t"), "x1d"),
    "build laws a law": (lambda: build(laws=ac.laws.SpeedGradient()), "laws"),
    "build laws holds text": (lambda: build(laws=["sg"]), "laws[0]"),
    "build x0 short": (lambda: build(x0=[0.5]), "plant.x0"),
    "build x0 a number": (lambda: build(x0=0.5), "plant.x0"),
    "build simulation unknown key": (lambda: build(t_end=None, simulation={"bogus": 1}), "simulation.bogus"),
    "build simulation no t_end": (lambda: build(t_end=None, simulation={"dt": 1e-3}), "simulation.t_end"),
    "build simulation a number": (lambda: build(t_end=None, simulation=1.0), "simulation"),
    # python-control interop, results
    "plant_system text": (lambda: ac.interop.plant_system("x"), "plant"),
    "controller_system text": (lambda: ac.interop.controller_system("x", K, ac.laws.SpeedGradient()), "plant"),
    "closed_loop_system x0 short": (
        lambda: ac.interop.closed_loop_system(PLANT, K, ac.laws.SpeedGradient(), REF, [0.5]),
        "x0",
    ),
    "closed_loop_system x0 text": (
        lambda: ac.interop.closed_loop_system(PLANT, K, ac.laws.SpeedGradient(), REF, "0.5"),
        "x0",
    ),
    "Result.load a number": (lambda: ac.Result.load(42), "path"),
    "Result.load None": (lambda: ac.Result.load(None), "path"),
    "save a number": (lambda: run().save(42), "path"),
    # the exported C
    "export prefix 300 characters": (
        lambda: export_c(
            K, ac.laws.SpeedGradient(), REF, model=ac.Model(BASIS, [0.3, 0.1, 0.3]), ts=1e-3, prefix="a" * 300
        ),  # fmt: skip
        "prefix",
    ),
}
