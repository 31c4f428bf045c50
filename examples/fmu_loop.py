"""The controller FMU and the plant FMU of a scenario closed by a plain FMPy master loop (adaptcomp export --fmu).

    adaptcomp export yoo-yang-2005 --law proposed --ts 1e-3 --fmu ctl.fmu --plant-fmu plant.fmu
    python examples/fmu_loop.py ctl.fmu plant.fmu 10.0

At each step the master reads the plant's measured y, gives it to the controller, reads u (the sample's, held
over the step) and steps both.  Prints t, u, x1 every second.
"""

import sys

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def closed_loop(ctl_fmu: str, plant_fmu: str, t_end: float):
    """(t, u, x, theta_hat) of the loop, one row per sample."""
    fmus, refs = [], []
    for path in (ctl_fmu, plant_fmu):
        md = read_model_description(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmus.append(fmu)
        refs.append({v.name: v.valueReference for v in md.modelVariables})
        ts = float(md.defaultExperiment.stepSize)
    (ctl, plant), (rc, rp) = fmus, refs
    n = sum(1 for name in rc if name.startswith("y["))
    r = sum(1 for name in rc if name.startswith("theta_hat["))
    rows = []
    for k in range(int(round(t_end / ts)) + 1):
        t = k * ts
        y = plant.getReal([rp[f"y[{i + 1}]"] for i in range(n)])
        ctl.setReal([rc[f"y[{i + 1}]"] for i in range(n)], y)
        u, *th = ctl.getReal([rc["u"]] + [rc[f"theta_hat[{j + 1}]"] for j in range(r)])
        x = plant.getReal([rp[f"x[{i + 1}]"] for i in range(n)])
        rows.append([t, u, *x, *th])
        ctl.doStep(currentCommunicationPoint=t, communicationStepSize=ts)
        plant.setReal([rp["u"]], [u])
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=ts)
    for fmu in fmus:
        fmu.terminate()
        fmu.freeInstance()
    rows = np.array(rows)
    return rows[:, 0], rows[:, 1], rows[:, 2 : 2 + n], rows[:, 2 + n :]


if __name__ == "__main__":
    t, u, x, th = closed_loop(sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else 10.0)
    for k in range(0, t.size, max(1, int(round(1.0 / (t[1] - t[0]))))):
        print(f"{t[k]:6.2f}  u {u[k]: .6f}  x1 {x[k, 0]: .6f}")
