"""simulate() reuses what it derived from its parts only while they are in the same state.

A repeated call with the same parts skips their checks, the assembly and the packing
(``adaptcomp._snapshot``): these tests hold that a part changed in place between two calls --
an array entry, an attribute, a list, a dict -- is seen by the next call exactly as a fresh part
would be, that a part made invalid in place is refused as before, and that every shipped part
is pictured (so the reuse applies to them), while a user's class is not (so it takes the full path).
"""

import importlib
import math
import sys

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp._snapshot import snapshot
from adaptcomp.errors import InputError
from adaptcomp.laws import REGISTRY

SIM = importlib.import_module("adaptcomp.simulate")  # the module (adaptcomp.simulate is the function)
CASE = ["sign(x2)", "x1", "x2"]
RUN = dict(x0=[0.5, 0.0], t_end=1.0, dt=1e-3)


def parts(**law):
    law = ac.laws.SpeedGradient(gamma=law.get("gamma", 120))
    return (
        ac.Plant(2, CASE, [0.3, 0.1, 0.3]),
        ac.LinearizingControl(gains=[10, 5]),
        law,
        ac.Reference("A*cos(t)", constants={"A": 1.0}),
    )


def same_run(a, b):
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("time", "x", "z", "e", "u", "V", "theta_hat"))


def test_a_repeated_call_reuses_its_preparation_and_gives_the_same_run():
    p = parts()
    first = ac.simulate(*p, **RUN)
    kept = SIM._PREPARED[tuple(map(id, (*p, None, None, None, None)))]
    second = ac.simulate(*p, **RUN)
    assert SIM._PREPARED[tuple(map(id, (*p, None, None, None, None)))] is kept
    assert same_run(first, second)
    assert second.info["settings"] == first.info["settings"] and second.info["parts"] == first.info["parts"]
    second.info["settings"]["dt"] = 99.0  # a result's provenance is its own: the next run's is not changed
    second.info["parts"]["law"] = "changed"
    third = ac.simulate(*p, **RUN)
    assert third.info["settings"]["dt"] == 1e-3 and third.info["parts"]["law"] == first.info["parts"]["law"]


@pytest.mark.parametrize(
    "change",
    [
        ("plant theta entry", lambda p: p[0].theta.__setitem__(1, 0.4)),
        ("plant theta replaced", lambda p: setattr(p[0], "theta", np.array([0.3, 0.1, 0.5]))),
        ("gain attribute", lambda p: setattr(p[2], "gamma", 60)),
        ("gain made a list", lambda p: setattr(p[2], "gamma", [60.0, 120.0, 120.0])),
        ("reference constant", lambda p: p[3].constants.__setitem__("A", 0.5)),
        ("control gains entry", lambda p: p[1].k.__setitem__(0, 12.0)),
    ],
    ids=lambda c: c[0],
)
def test_a_part_changed_in_place_is_seen_by_the_next_call(change):
    p = parts()
    before = ac.simulate(*p, **RUN)
    change[1](p)
    after = ac.simulate(*p, **RUN)
    fresh = parts()
    change[1](fresh)
    expected = ac.simulate(*fresh, **RUN)  # the same change made to parts never run before
    assert same_run(after, expected)
    assert not same_run(after, before)
    assert after.info["parts"] == expected.info["parts"]


def test_a_part_made_invalid_in_place_is_refused_by_the_next_call():
    p = parts()
    ac.simulate(*p, **RUN)
    p[2].gamma = -1.0
    with pytest.raises(InputError) as err:
        ac.simulate(*p, **RUN)
    assert err.value.field == "gamma" and "-1" in str(err.value)
    p[2].gamma = 120
    ac.simulate(*p, **RUN)
    p[2].gamma = True  # equal to 1, but not a number: the type is part of the state
    with pytest.raises(InputError) as err:
        ac.simulate(*p, **RUN)
    assert err.value.field == "gamma"


def test_other_settings_are_a_new_preparation():
    p = parts()
    a = ac.simulate(*p, **RUN)
    b = ac.simulate(*p, **{**RUN, "t_end": 2.0})
    c = ac.simulate(*p, **{**RUN, "t_end": 2})  # an int: the same numbers
    assert a.time[-1] == 1.0 and b.time[-1] == 2.0 and c.time[-1] == 2.0 and same_run(b, c)
    with pytest.raises(InputError) as err:
        ac.simulate(*p, **{**RUN, "t_end": 1.0005})
    assert err.value.field == "dt"


def test_the_preparations_kept_are_bounded():
    for _ in range(SIM._KEEP + 5):
        ac.simulate(*parts(), **RUN)
    assert len(SIM._PREPARED) <= SIM._KEEP


class _Tuned(ac.laws.SpeedGradient, register=False):
    """A user's subclass: not pictured, so every call takes the full path."""


def test_a_user_class_is_not_pictured_and_takes_the_full_path():
    p = parts()
    law = _Tuned(gamma=120)
    assert snapshot(law) is None and snapshot(p[0], law) is None
    a = ac.simulate(p[0], p[1], law, p[3], **RUN)
    law.gamma = 60
    b = ac.simulate(p[0], p[1], law, p[3], **RUN)
    expected = ac.simulate(*parts(gamma=60), **RUN)
    assert same_run(b, expected) and not same_run(a, b)


def test_snapshot_sees_every_kind_of_change():
    plant = ac.Plant(2, CASE, [0.3, 0.1, 0.3])
    s, theta = snapshot(plant), plant.theta.copy()
    assert s is not None and s.holds(plant)
    back = lambda: setattr(plant, "theta", theta.copy())  # noqa: E731
    for change, undo in [
        (lambda: plant.theta.__setitem__(0, 0.31), lambda: plant.theta.__setitem__(0, 0.3)),
        (lambda: setattr(plant, "theta", theta.astype(np.float32)), back),  # the same numbers as float32
        (lambda: setattr(plant, "theta", theta.reshape(3, 1)), back),
        (lambda: plant.basis.append("x1"), lambda: plant.basis.pop()),
        (lambda: plant.basis.__setitem__(1, "x2"), lambda: plant.basis.__setitem__(1, "x1")),
        (lambda: plant.constants.__setitem__("m", 1.0), lambda: plant.constants.pop("m")),
        (lambda: setattr(plant, "extra", 1), lambda: delattr(plant, "extra")),
        (lambda: setattr(plant, "n", 2.0), lambda: setattr(plant, "n", 2)),
    ]:  # fmt: skip
        change()
        assert not s.holds(plant)
        undo()
        assert s.holds(plant)
    assert not s.holds(ac.Plant(2, CASE, [0.3, 0.1, 0.3]), 1) and not s.holds(None)
    law = ac.laws.SpeedGradient(gamma=120, sigma=0.1)
    t = snapshot(law)
    law._robust.sigma = 0.2  # a nested part of adaptcomp's
    assert not t.holds(law)
    law._robust.sigma = 0.1
    assert t.holds(law)
    law.gamma = math.nan
    u = snapshot(law)
    assert u.holds(law)  # the same object: the same state
    law.gamma = float("nan")
    assert not u.holds(law)  # another NaN equals nothing: taken as a change (the full path decides)


def test_what_cannot_be_vouched_for_is_not_pictured():
    plant = ac.Plant(2, CASE, [0.3, 0.1, 0.3])
    assert snapshot(lambda: 1) is None
    assert snapshot(np.array([object()])) is None
    assert snapshot({"a": [1, {"b": object()}]}) is None
    assert snapshot({(1, 2): 3.0}) is not None and snapshot({plant: 1}) is None  # a key must be immutable
    assert snapshot({1, (2.0, "a")}) is not None and snapshot({plant}) is None
    cycle = []
    cycle.append(cycle)
    assert snapshot(cycle) is None


def _shipped_parts():
    lugre = ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1)
    yield "plant with friction, forces, a disturbance", ac.Plant(2, CASE, [0.3, 0.1, 0.3], forces=["0.1*x1"],
                                                                 friction=lugre, b=1.2,
                                                                 disturbance="0.1*sin(t)")  # fmt: skip
    yield "control from poles", ac.LinearizingControl(poles=[-2, -3], Q=[[2, 0], [0, 1]])
    yield "reference model", ac.ReferenceModel(samples=[[0.0, 0.0], [1.0, 0.5]], bandwidth=8.0)
    yield "model", ac.Model(CASE, [0.3, 0.1, 0.3])
    yield "sampled", ac.Sampled(ts=2e-3, substeps=4, delay=True)
    yield "sensors", ac.Sensors(noise=[1e-3, 0.0], seed=1, quantize={"x1": 1e-4}, velocity="difference")
    yield "actuator", ac.Actuator(u_max=5.0, rate_max=400.0)
    for name, cls in REGISTRY.items():
        yield f"law {name}", cls()
    yield "robust sg", ac.laws.SpeedGradient(sigma=0.1, dead_zone=1e-3, projection=([0, 0, 0], [1, 1, 1]))


@pytest.mark.parametrize("name,part", list(_shipped_parts()), ids=[n for n, _ in _shipped_parts()])
def test_every_shipped_part_is_pictured(name, part):
    s = snapshot(part)
    assert s is not None, f"{name}: simulate would check and assemble it again on every call"
    assert s.holds(part)


def test_snapshot_compares_items_by_type_and_value_and_looks_inside_what_holds_arrays(monkeypatch):
    """Equal items that are other objects still hold (a list rebuilt with equal numbers); 1 for 1.0 does not;
    an array inside a tuple, a tuple of tuples or a list is compared by its bytes, not taken as immutable; a key
    missing is a change even where the value was None; the same NaN object is the same state."""
    values = [1.5, 2.0, "a"]
    s = snapshot(values)
    assert s.holds([float("1.5"), 2.0, "a"])  # equal, not the same objects
    assert not s.holds([1.5, 2, "a"])  # 2 for 2.0: another type
    assert snapshot([1]).holds([1]) and not snapshot([1]).holds([1.0]) and not snapshot([1]).holds([True])
    for box in [lambda a: (a, a.copy()), lambda a: ((a,),), lambda a: [a], lambda a: {"lo": a}]:
        arr = np.array([0.0, 1.0])
        held = box(arr)
        t = snapshot(held)
        assert t.holds(held)
        arr[0] = -5.0  # changed in place inside a tuple, a tuple of tuples, a list, a dict
        assert not t.holds(held)
    law = ac.laws.SpeedGradient(projection=([0, 0, 0], [1, 1, 1]))
    u = snapshot(law)
    law._robust.projection[0][1] = 0.5  # the box's lo, an array in a tuple of a nested part
    assert not u.holds(law)
    assert not snapshot({"a": None}).holds({"b": None})
    nan = [math.nan]
    assert snapshot(nan).holds(nan)
    assert snapshot(snapshot(1.0)) is None  # a class of adaptcomp's without a __dict__ (slots): not pictured
    with monkeypatch.context() as m:
        m.delitem(sys.modules, "sympy")  # a process that has not imported sympy: no expression can be in it
        v = snapshot(1.0, [2, "b"], {"c": (3.0,)})
    assert v is not None and v.holds(1.0, [2, "b"], {"c": (3.0,)})
