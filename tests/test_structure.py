"""A part's structure is derived from its settings (adaptcomp.part), so no setting that changes the program can be
left out of the kernel's key.

Every structural setting of every realism part and of the truth's friction is flipped, one at a time, in this
process: each must give another kernel, and the numbers a fresh process gives for the same parts.
"""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
import sympy as sp

import adaptcomp as ac
from adaptcomp import stiffness
from adaptcomp.kernel.engine import kernel_for
from adaptcomp.kernel.loop import assemble_with_values
from adaptcomp.parts.part import NUMBER, Part, structural
from adaptcomp.parts.realism import Realism

CASE = ["sign(x2)", "x1", "x2"]
THETA = [0.3, 0.1, 0.3]


def _parts(controller="ac.Sampled(ts=2e-3, substeps=2)", sensors="ac.Sensors()", actuator="ac.Actuator(u_max=50.0)",
           friction=None) -> str:  # fmt: skip
    """The realism parts as Python source (a fresh process builds them from the same text)."""
    kw = {"controller": controller, "sensors": sensors, "actuator": actuator, "friction": friction}
    return "dict(" + ", ".join(f"{k}={v}" for k, v in kw.items() if v is not None) + ")"


LUGRE = "ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1)"
BASE = _parts()
FLIPS = [  # (what is flipped from the base, the parts)
    ("base", BASE),
    ("controller.delay", _parts(controller="ac.Sampled(ts=2e-3, substeps=2, delay=True)")),
    ("sensors.noise", _parts(sensors="ac.Sensors(noise=[1e-3, 1e-2])")),
    ("sensors.quantize", _parts(sensors="ac.Sensors(quantize={'x1': 1e-3})")),
    ("sensors.velocity=difference", _parts(sensors="ac.Sensors(velocity='difference')")),
    ("sensors.velocity=filtered", _parts(sensors="ac.Sensors(velocity='filtered', tau=0.01)")),
    ("sensors.velocity=alpha-beta", _parts(sensors="ac.Sensors(velocity='alpha-beta', alpha=0.5, beta=0.1)")),
    ("actuator.u_max", _parts(actuator="ac.Actuator(rate_max=2000.0)")),
    ("actuator.rate_max", _parts(actuator="ac.Actuator(u_max=50.0, rate_max=2000.0)")),
    ("no sensors", _parts(sensors=None)),
    ("no actuator", _parts(actuator=None)),
    ("plant.friction", _parts(friction="ac.friction.Coulomb(Fc=0.3, sigma2=0.1)")),
    ("plant.friction=lugre", _parts(controller="ac.Sampled(ts=2e-3, substeps=20)", friction=LUGRE)),
]

RUN = """
import json, sys
import numpy as np
import adaptcomp as ac

def parts(text):
    kw = eval(text)
    friction = kw.pop("friction", None)
    plant = ac.Plant(2, friction=friction) if friction is not None else ac.Plant(2, {case!r}, {theta!r})
    return plant, kw

def run(text):
    plant, kw = parts(text)
    res = ac.simulate(plant, ac.LinearizingControl(gains=[10.0, 5.0]), ac.laws.SpeedGradient(gamma=120),
                      ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=0.2, model=ac.Model({case!r}, {theta!r}), **kw)
    return [float(v) for v in np.concatenate([res.u, res.theta_hat[:, 0], res.x[:, 0]])]
"""


def _namespace():
    ns: dict = {}
    exec(RUN.format(case=CASE, theta=THETA), ns)  # noqa: S102 - the same code as the fresh processes run
    return ns


def _kernels_and_numbers(ns, run: bool = True) -> tuple[dict, dict]:
    """Each flip's numbers in this process (if ``run``) and its kernel's digest (the base again last: it must
    find its own kernel again)."""
    here, digests = {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", stiffness.StiffnessWarning)
        for name, text in FLIPS + FLIPS[:1]:
            if run:
                here[name] = ns["run"](text)
            plant, kw = ns["parts"](text)
            kw.pop("friction", None)
            loop = assemble_with_values(plant, ac.LinearizingControl(gains=[10.0, 5.0]),
                                        ac.laws.SpeedGradient(gamma=120), ac.Reference("cos(t)"),
                                        Realism(model=ac.Model(CASE, THETA), **kw)).loop  # fmt: skip
            digests.setdefault(name, kernel_for(loop).digest)
            assert kernel_for(loop).digest == digests[name], name
    return here, digests


def test_every_structural_setting_flipped_in_one_process_gives_another_kernel():
    """The half of the test below that mutation testing can run (a fresh process sees the unmutated code)."""
    _, digests = _kernels_and_numbers(_namespace(), run=False)
    assert len(set(digests.values())) == len(FLIPS), "two settings share a kernel"


def test_every_structural_setting_flipped_in_one_process_gives_another_kernel_and_a_fresh_process_numbers(tmp_path):
    here, digests = _kernels_and_numbers(_namespace())
    assert len(set(digests.values())) == len(FLIPS), "two settings share a kernel"
    script = tmp_path / "fresh.py"
    script.write_text(RUN.format(case=CASE, theta=THETA) + "\nprint(json.dumps(run(sys.argv[1])))\n")
    procs = {name: subprocess.Popen([sys.executable, str(script), text], stdout=subprocess.PIPE, text=True)
             for name, text in FLIPS}  # fmt: skip
    for name, proc in procs.items():
        out, _ = proc.communicate(timeout=600)
        assert proc.returncode == 0, name
        assert np.array_equal(np.array(json.loads(out)), np.array(here[name])), name


def test_a_delay_after_a_run_without_it_in_the_same_process_starts_from_u_0_0():
    """The mutation that left ``delay`` out of Sampled's structure reused the no-delay kernel: u_0 = 4.006."""
    ns = _namespace()
    plain = ns["run"](BASE)
    delayed = ns["run"](FLIPS[1][1])
    assert plain[0] != 0.0 and delayed[0] == 0.0


def test_the_structure_keeps_none_booleans_texts_and_shapes_and_drops_numbers():
    assert structural({"a": 1.0, "b": None, "c": True, "d": "x", "e": np.zeros(3), "f": {"x1": 2.0}}) == (
        ("a", NUMBER),
        ("b", None),
        ("c", True),
        ("d", "x"),
        ("e", (NUMBER, (3,))),
        ("f", (("x1", NUMBER),)),
    )
    assert ac.Sensors(noise=[1.0, 2.0]).structure() == ac.Sensors(noise=[3.0, 4.0], seed=5).structure()
    assert ac.Sensors(tau=0.1, velocity="filtered").structure() != ac.Sensors(velocity="difference").structure()
    assert ac.Actuator(u_max=1.0).structure() != ac.Actuator(u_max=1.0, rate_max=2.0).structure()
    assert ac.Sampled(1e-3, substeps=1).structure() == ac.Sampled(2e-3, substeps=4).structure()
    # substeps left to the run are chosen before the loop is assembled: the chosen ones are a number
    assert ac.Sampled(1e-3).resolved(h_max=1e-4).structure() == ac.Sampled(2e-3, substeps=4).structure()


def test_the_friction_check_after_a_run_reads_the_friction_state_behind_a_reference_model():
    """With a LuGre truth behind a reference model, y = [x, z, w (reference), w_f (friction)]: the check reads
    w_f by name. The mutation that sliced n + n_z read x1d as the bristle state: it warned on a stable run."""
    lugre = ac.friction.LuGre(sigma0=1e3, sigma1=30.0, sigma2=0.3, Fc=0.3, Fs=0.45, vs=0.1)
    plant = ac.Plant(2, friction=lugre)
    ref = ac.ReferenceModel("sign(sin(t))", bandwidth=5)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always", stiffness.StiffnessWarning)
        res = ac.simulate(plant, ac.LinearizingControl(gains=[10.0, 5.0]), ac.laws.SpeedGradient(gamma=120), ref,
                          x0=[0.5, 0.0], t_end=2.0, model=ac.Model(CASE, THETA),
                          controller=ac.Sampled(ts=1e-3, substeps=100))  # fmt: skip
    assert res.status == "ok" and not [w for w in seen if "friction state reached" in str(w.message)]
    loop = assemble_with_values(plant, ac.LinearizingControl(gains=[10.0, 5.0]), ac.laws.SpeedGradient(gamma=120),
                                ref, Realism(model=ac.Model(CASE, THETA),
                                             controller=ac.Sampled(ts=1e-3, substeps=100))).loop  # fmt: skip
    f = loop.indices("friction")
    w = loop.indices("reference")
    assert len(f) == 1 and len(w) == 2 and w[-1] < f[0]

    class Run:
        T = np.array([0.0, 1.0])
        Y = np.zeros((2, loop.n_y))

    Run.Y[:, w] = 5.0  # a reference model far from the friction's range: not the friction's business
    assert stiffness.check_after(plant, loop, Run) == []
    Run.Y[1, f[0]] = 10 * lugre.state_range()
    with pytest.warns(stiffness.StiffnessWarning, match="first at t = 1"):
        assert len(stiffness.check_after(plant, loop, Run)) == 1


class _Setting:
    def __init__(self, v):
        self.v = v

    def __repr__(self):
        return f"Setting({self.v!r})"


def test_the_structure_keeps_flags_texts_formulas_and_other_objects_of_any_container():
    """What mutation testing found: numpy's flags, lists, arrays of flags or texts, sympy expressions and other
    objects each keep what can change the code."""
    assert structural(np.True_) is True and structural(np.False_) is False
    assert structural([1.0, "a", None, (2, True)]) == (NUMBER, "a", None, (NUMBER, True))
    assert structural(np.array([True, False])) == ("array", "|b1", (2,), (True, False))
    assert structural(np.array([True, False])) != structural(np.array([False, False]))
    assert structural(np.array(["x1", "x2"])) == ("array", "<U2", (2,), ("x1", "x2"))
    assert structural(np.array([1.0, 2.0])) == (NUMBER, (2,)) == structural(np.array([3.0, 4.0]))
    x, y = sp.symbols("x y")
    assert structural(x + 1) == sp.srepr(x + 1) and structural(x) != structural(y)
    assert structural(_Setting(1)) == ("_Setting", "Setting(1)") != structural(_Setting(2))


def test_a_part_s_structure_is_its_module_its_class_and_its_settings():
    class Gain(Part):
        def __init__(self, k, mode):
            self.k, self.mode = k, mode

    class Other(Gain):
        pass

    assert Gain(1.0, "a").structure() == (__name__, Gain.__qualname__, (("k", NUMBER), ("mode", "a")))
    assert Gain(1.0, "a").structure() == Gain(2.0, "a").structure() != Gain(1.0, "b").structure()
    assert Other(1.0, "a").structure()[1:] != Gain(1.0, "a").structure()[1:]
