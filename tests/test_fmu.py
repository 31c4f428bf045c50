"""The controller and the plant as FMI 2.0 co-simulation FMUs (issue 28, part 2), checked by FMPy.

- fmpy.validation accepts both modelDescription.xml files with no problem;
- driven by a sampled-data run's measurements, the controller FMU gives the run's u and theta_hat to 1e-12
  (measured: bit for bit);
- the two FMUs closed by the plain FMPy master of examples/fmu_loop.py reproduce the run to 1e-9 (bit for bit);
- fmpy.simulate_fmu on the plant FMU with the run's u reproduces the truth to 1e-9;
- new gains k solve P again, gains that do not make A Hurwitz are an error, and so is a step that is not Ts;
- a scenario without Ts, --float and a name without .fmu are refused, and nothing is written.
"""

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import adaptcomp as ac
from _helpers import Q4096, lugre_servo
from adaptcomp.deploy.fmu import export_fmu, export_plant_fmu
from adaptcomp.files.scenario import find, load, loads

fmpy = pytest.importorskip("fmpy", reason="FMPy (the test extra fmpy) checks the FMUs")
pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc): the FMU's binary is not built")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from fmu_loop import closed_loop  # noqa: E402

CASE = load(find("yoo-yang-2005"))
SENSORS = f'noise = [5e-5, 0.0]\nseed = 3\nquantize = {{x1 = {Q4096!r}}}\nvelocity = "filtered"\ntau = 5e-4'
SERVO = loads(lugre_servo(sigma0=1e4, sigma1=100.0, t_end=1.0, substeps=25, u_max=2.0, name="encoder-servo",
                          sensors=SENSORS).replace("u_max = 2.0", "u_max = 2.0\nrate_max = 400.0"))  # fmt: skip


def _run(sc, t_end):
    return sc.run(sc.laws[-1] if sc is CASE else sc.laws[0], t_end=t_end) if sc.realism.controller else \
        ac.simulate(sc.plant, sc.control, sc.laws[-1].law, sc.reference, x0=sc.x0, t_end=t_end, dt=1e-3,
                    controller=ac.Sampled(ts=1e-3))  # fmt: skip


def _slave(path):
    """The FMU instantiated and initialized by FMPy, and its value references by name."""
    from fmpy.fmi2 import FMU2Slave

    md = fmpy.read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier)  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = {}
    for name, sc in (("case", CASE), ("servo", SERVO)):
        d = tmp_path_factory.mktemp(name)
        out[name] = (sc, export_fmu(sc, "proposed", ts=1e-3, out=d / "ctl.fmu"),
                     export_plant_fmu(sc, "proposed", ts=1e-3, out=d / "plant.fmu"))  # fmt: skip
    return out


@pytest.mark.parametrize("name", ["case", "servo"])
def test_fmpy_validates_both_model_descriptions(fmus, name):
    from fmpy.validation import validate_fmu

    _, ctl, plant = fmus[name]
    assert validate_fmu(str(ctl)) == [] and validate_fmu(str(plant)) == []
    md = fmpy.read_model_description(str(ctl))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None and float(md.defaultExperiment.stepSize) == 1e-3
    kinds = {v.name: (v.causality, v.variability) for v in md.modelVariables}
    assert kinds["y[1]"] == ("input", "discrete") and kinds["u"] == ("output", "discrete")
    assert kinds["k[1]"] == ("parameter", "tunable") and kinds["adapt"] == ("parameter", "tunable")
    assert kinds["law_Gamma[1]"] == ("parameter", "tunable") and "ts" not in kinds


@pytest.mark.parametrize("name", ["case", "servo"])
def test_the_two_fmus_closed_by_a_plain_fmpy_master_are_the_run(fmus, name):
    sc, ctl, plant = fmus[name]
    res = _run(sc, 1.0)
    t, u, x, th = closed_loop(str(ctl), str(plant), 1.0)
    assert np.array_equal(t, res.time)
    assert np.abs(u - res.u).max() <= 1e-9 * np.abs(res.u).max()
    assert np.abs(x - res.x).max() <= 1e-9 and np.abs(th - res.theta_hat).max() <= 1e-9


@pytest.mark.parametrize("name", ["case", "servo"])
def test_the_controller_fmu_on_the_run_s_measurements_is_the_run(fmus, name):
    sc, ctl, _ = fmus[name]
    res = _run(sc, 1.0)
    Y = np.column_stack([res.extra["y1"], res.extra["y2"]]) if "y1" in res.extra else res.x
    fmu, vr = _slave(ctl)
    U, TH = [], []
    for k, t in enumerate(res.time):
        fmu.setReal([vr["y[1]"], vr["y[2]"]], list(Y[k]))
        u, *th = fmu.getReal([vr["u"], vr["theta_hat[1]"], vr["theta_hat[2]"], vr["theta_hat[3]"]])
        U.append(u)
        TH.append(th)
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
    fmu.terminate()
    fmu.freeInstance()
    assert np.abs(np.array(U) - res.u).max() <= 1e-12 * np.abs(res.u).max()
    assert np.abs(np.array(TH) - res.theta_hat).max() <= 1e-12


@pytest.mark.parametrize("name", ["case", "servo"])
def test_simulate_fmu_on_the_plant_with_the_run_s_u_is_the_truth(fmus, name):
    sc, _, plant = fmus[name]
    res = _run(sc, 1.0)
    sig = np.array(list(zip(res.time, res.u)), dtype=[("time", float), ("u", float)])
    out = fmpy.simulate_fmu(str(plant), start_time=0.0, stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                            input=sig, output=["x[1]", "x[2]", "y[1]"])  # fmt: skip
    assert np.abs(np.column_stack([out["x[1]"], out["x[2]"]]) - res.x).max() <= 1e-9
    assert np.abs(out["y[1]"] - res.extra["y1"]).max() <= 1e-9 if "y1" in res.extra else True


def test_tuned_gains_solve_p_again_and_unstable_gains_or_another_step_are_errors(fmus):
    from fmpy.fmi1 import FMICallException

    _, ctl, _ = fmus["case"]
    fmu, vr = _slave(ctl)
    P = ["P[1]", "P[2]", "P[3]", "P[4]"]
    before = fmu.getReal([vr[p] for p in P])
    fmu.setReal([vr["k[1]"], vr["k[2]"]], [16.0, 8.0])
    after = np.array(fmu.getReal([vr[p] for p in P])).reshape(2, 2)
    want = ac.LinearizingControl(gains=[16.0, 8.0]).P(2)  # the design's Q, for these gains
    assert not np.allclose(after, np.reshape(before, (2, 2))) and np.allclose(after, want, rtol=1e-10, atol=1e-12)
    with pytest.raises(FMICallException):
        fmu.setReal([vr["k[1]"], vr["k[2]"]], [-1.0, 5.0])  # A not Hurwitz: refused, p unchanged
    assert np.allclose(np.array(fmu.getReal([vr[p] for p in P])).reshape(2, 2), want)
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=2e-3)
    fmu.freeInstance()


def test_an_fmu_that_cannot_be_one_is_refused_and_nothing_is_written(tmp_path, capsys):
    from adaptcomp.cli import main

    out = tmp_path / "x.fmu"
    assert main(["export", "yoo-yang-2005", "--law", "proposed", "--fmu", str(out)]) == 2  # no Ts: continuous
    assert "--ts" in capsys.readouterr().err and not out.exists()
    for args, says in ((["--fmu", str(out), "--float"], "--float does not go with --fmu"),
                       (["--fmu", str(tmp_path / "x.zip")], "--fmu: an FMU's file name ends in .fmu")):  # fmt: skip
        assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", *args]) == 2
        assert says in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    assert main(["export", "yoo-yang-2005", "--law", "proposed", "--ts", "1e-3", "--fmu", str(out), "--plant-fmu",
                 str(tmp_path / "p.fmu")]) == 0  # fmt: skip
    assert out.exists() and (tmp_path / "p.fmu").exists()


def test_the_inputs_start_at_their_start_values_and_a_refused_call_changes_nothing(fmus):
    from fmpy.fmi1 import FMICallException

    _, ctl, _ = fmus["case"]
    fmu, vr = _slave(ctl)
    assert fmu.getReal([vr["y[1]"], vr["y[2]"]]) == [0.5, 0.0]  # the XML's start values, x0
    gamma = fmu.getReal([vr["law_Gamma[1]"]])
    with pytest.raises(FMICallException):
        fmu.setReal([vr["law_Gamma[1]"], vr["k[1]"]], [99.0, -1.0])  # unstable gains in the same call
    assert fmu.getReal([vr["law_Gamma[1]"]]) == gamma and fmu.getReal([vr["k[1]"]]) == [10.0]
    fmu.freeInstance()
