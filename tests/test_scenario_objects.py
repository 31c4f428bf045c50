"""Python and files meet: a Scenario built from objects, written as TOML, read back, and swept in memory."""

from __future__ import annotations

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import Scenario, load, loads, packaged, shipped

PLANT = ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3])


def built() -> Scenario:
    return Scenario.build(
        PLANT, ac.LinearizingControl(poles=[-2 + 1j, -2 - 1j], Q=[[2.0, 0.0], [0.0, 1.0]]),
        {"proposed": ac.laws.SpeedGradient(gamma=[100.0, 120.0, 140.0]), "Huang": ac.laws.Huang(q="1 + x1**2")},
        ac.ReferenceModel(samples=[[0.0, 0.0], [1.0, 1.0], [3.0, -1.0]], interpolation="hold", bandwidth=15.0),
        x0=[0.5, 0.0], t_end=4.0, metrics={"after": 2.0}, name="mine", description="built in Python",
    )  # fmt: skip


def test_a_scenario_built_from_objects_round_trips_through_toml_and_runs_the_same(tmp_path):
    sc = built()
    text = sc.to_toml()
    again = loads(text, file="again.toml")
    assert again.to_toml() == text
    assert [s.label for s in again.laws] == ["proposed", "Huang"] and again.metrics == {"after": 2.0}
    assert np.allclose(again.control.Q, [[2.0, 0.0], [0.0, 1.0]]) and np.allclose(again.control.k, sc.control.k)
    for a, b in zip(sc.laws, again.laws):
        r1, r2 = sc.run(a), again.run(b)
        assert np.array_equal(r1.x, r2.x) and np.array_equal(r1.theta_hat, r2.theta_hat)
    path = sc.save(tmp_path / "mine.toml")
    assert load(path).to_toml() == text


@pytest.mark.parametrize("name", list(shipped()))
def test_every_shipped_scenario_round_trips(name):
    sc = load(packaged(name))
    again = loads(sc.to_toml())
    assert again.to_toml() == sc.to_toml()
    assert [(s.label, s.law.structure()) for s in again.laws] == [(s.label, s.law.structure()) for s in sc.laws]
    assert again.simulation == sc.simulation and again.metrics == sc.metrics


def test_a_scenario_in_memory_is_swept():
    sc = built()
    table = ac.sweep(sc, {"laws.proposed.gamma": [50.0, 100.0]}, metrics=["iae_e1"])
    assert len(table) == 3 and (table["status"] == "ok").all()  # Huang once: the gain is the proposed law's
    mine = table[(table["law"] == "proposed") & (table["laws.proposed.gamma"] == 100.0)]["iae_e1"].iloc[0]
    alone = sc.run(sc.laws[0], t_end=4.0)
    expected = ac.simulate(PLANT, sc.control, ac.laws.SpeedGradient(gamma=100.0), sc.reference, x0=[0.5, 0.0],
                           t_end=4.0).metrics()["iae_e1"]  # fmt: skip
    assert mine == pytest.approx(expected, rel=1e-12) and alone.status == "ok"


def test_a_bad_object_is_refused_as_a_file_would_be():
    with pytest.raises(InputError, match=r"plant.x0: x0 has 3 values but 2 are needed"):
        Scenario.build(PLANT, ac.LinearizingControl(gains=[10, 5]), [ac.laws.SpeedGradient(gamma=1.0)],
                       ac.Reference("cos(t)"), x0=[0.5, 0.0, 1.0], t_end=1.0)  # fmt: skip


@pytest.mark.parametrize(("lines", "says"), [
    ("after = 0.0", None),  # [t0, t_end): t0 is inside
    ("after = 10.0", "metrics.after: after = 10.0 is outside the run [t0, t_end) = [0.0, 10.0)"),
    ("window_start = 2.0\nwindow_end = 2.0", None),  # a window of one instant
    ("window_start = 3.0\nwindow_end = 2.0", "metrics.window_start: window_start = 3.0 is after window_end = 2.0"),
])  # fmt: skip
def test_a_scenarios_metric_options_are_checked_at_their_edges(lines, says):
    from pathlib import Path

    from adaptcomp.files.scenario import ScenarioError, loads, packaged

    text = Path(packaged("yoo-yang-2005")).read_text().replace("after = 1.5 ", lines + "\n# ")
    if says is None:
        sc = loads(text)
        assert all(sc.metrics[k] == float(v) for k, v in (line.split(" = ") for line in lines.splitlines()))
        return
    with pytest.raises(ScenarioError) as err:
        loads(text)
    assert says in str(err.value) and err.value.field == says.split(":")[0]
