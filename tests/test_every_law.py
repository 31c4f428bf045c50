"""The common contract of every registered law, in the spirit of scikit-learn's common tests.

Parametrised over ``adaptcomp.laws.REGISTRY``: a law added later gets all of this without
writing a test.  What is checked (the contract is stated in ``adaptcomp.laws.base.Law``):

- it builds from its defaults, stores each setting under its own name, and
  ``type(law)(**law.get_params())`` gives the same structure and the same numbers;
- a ``[[laws]]`` entry written from its settings loads back to the same law (scenario round trip);
- it assembles on every plant it declares it applies to, and on the others raises
  NotApplicable naming the laws that do apply;
- its V does not rise beyond the allowance of test_lyapunov.py along a 10 s run of the case
  study (the Coulomb servo for the laws of one Coulomb coefficient): 2 max|V'| dt per sign
  change of x2, where f jumps, plus 1e-9 V(0) + 1e-12.
"""

import re

import numpy as np
import pytest
import sympy as sp

import adaptcomp as ac
from _helpers import crossings
from adaptcomp import _toml
from adaptcomp.errors import ContractError, InputError, NotApplicable
from adaptcomp.files.scenario import loads
from adaptcomp.kernel.loop import assemble
from adaptcomp.laws import REGISTRY
from adaptcomp.laws.base import Law, LawEquations, applicable, column, user_code

CASE = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=[0.3, 0.1, 0.3])
COULOMB = ac.Plant(order=2, basis=["sign(x2)"], theta=[0.3])
PLANTS = {
    "case study": CASE,
    "coulomb": COULOMB,
    "first order": ac.Plant(order=1, basis=["x1"], theta=[0.5]),
    "third order": ac.Plant(order=3, basis=["sign(x3)", "x1*x3"], theta=[0.2, -0.5]),
}
CONTROL = {
    1: ac.LinearizingControl(poles=[-2]),
    2: ac.LinearizingControl(gains=[10, 5]),
    3: ac.LinearizingControl(poles=[-2, -2.5, -3]),
}
NAMES = list(REGISTRY)


def applies(cls, plant) -> bool:
    try:
        cls().check_plant(plant)
    except NotApplicable:
        return False
    return True


def test_every_law_module_registered_itself():
    assert set(NAMES) >= {"none", "gradient", "sg", "huang", "friedland_park", "yazdizadeh_khorasani", "liao_chien"}
    for name, cls in REGISTRY.items():
        assert cls.name == name and getattr(ac.laws, cls.__name__) is cls and cls.__name__ in ac.laws.__all__


@pytest.mark.parametrize("name", NAMES)
def test_settings_are_stored_under_their_names_and_rebuild_the_law(name):
    cls = REGISTRY[name]
    law = cls()
    params = law.get_params()
    assert list(params) == cls.setting_names()
    for k in params:
        assert k in vars(law), f"{name}: the setting {k!r} is not stored under its own name"
    again = type(law)(**params)
    assert again.structure() == law.structure()
    assert repr(again) == repr(law)
    plant = CASE if applies(cls, CASE) else COULOMB
    a, b = law.parameters(plant), again.parameters(plant)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("name", NAMES)
def test_a_scenario_round_trip_gives_the_same_law(name):
    cls = REGISTRY[name]
    law = cls()
    plant = CASE if applies(cls, CASE) else COULOMB
    text = (
        _toml.table("[plant]", {"order": plant.n, "basis": plant.basis, "theta": plant.theta, "x0": [0.5, 0.0]})
        + _toml.table("[reference]", {"x1d": "cos(t)"})
        + _toml.table("[control]", {"gains": [10.0, 5.0]})
        + _toml.table("[simulation]", {"t_end": 1.0, "dt": 1e-3})
        + _toml.table("[[laws]]", {"law": name, "label": "it", **law.get_params()})
    )
    back = loads(text, file=f"{name}.toml").laws[0].law
    assert type(back) is cls and back.structure() == law.structure() and repr(back) == repr(law)
    a, b = law.parameters(plant), back.parameters(plant)
    assert all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("name", NAMES)
def test_it_assembles_where_it_applies_and_says_which_laws_apply_elsewhere(name):
    cls = REGISTRY[name]
    where = {label: applies(cls, plant) for label, plant in PLANTS.items()}
    assert any(where.values()), f"{name} applies to none of {list(PLANTS)}"
    for label, plant in PLANTS.items():
        ref = ac.Reference("cos(t)")
        if where[label]:
            loop = assemble(plant, CONTROL[plant.n], cls(), ref)
            assert loop.law_name == name and len(loop.outputs) == len(loop.output_names)
            continue
        with pytest.raises(NotApplicable) as err:
            assemble(plant, CONTROL[plant.n], cls(), ref)
        others = applicable(plant)
        assert name not in others and others
        assert str(err.value).endswith(f"Laws that apply to it: {', '.join(others)}")


@pytest.mark.parametrize("name", NAMES)
def test_V_does_not_rise_beyond_the_allowance(name):
    cls = REGISTRY[name]
    law = cls()
    plant = CASE if applies(cls, CASE) else COULOMB
    dt = 1e-3
    res = ac.simulate(plant, CONTROL[2], law, ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=10, dt=dt)
    if res.V is None:
        assert np.isnan(res.metrics()["V_max_increase"])
        return
    rate = np.max(np.abs(np.diff(res.V) / np.diff(res.time)))
    tol = 1e-9 * res.V[0] + 1e-12 + 2 * rate * dt * (crossings(res.x[:, 1]) + 1)
    assert res.metrics()["V_max_increase"] <= tol
    assert res.V[-1] < res.V[0]


# -- the structure is derived safely, with nothing declared -------------------------------------


class _Scaled(Law, register=False):
    """A test law: theta_hat' = -gain(x) phi s, where the formula and the shape are settings."""

    name = "scaled_test_law"

    def __init__(self, formula: str = "1", shape: str = "plain", gamma: float = 1.0, theta_hat0=None):
        super().__init__(theta_hat0)
        self.formula, self.shape, self.gamma = formula, shape, gamma

    def parameters(self, plant):
        return {**super().parameters(plant), "gamma": np.array([self.gamma])}

    def equations(self, ctx):
        from adaptcomp.expr import parse

        q = parse(self.formula, {f"x{i + 1}": x for i, x in enumerate(ctx.x)})
        z = column(ctx.state("theta_hat", ctx.r))
        phi = column(ctx.phi)
        k = ctx.param("gamma")[0] * (2 if self.shape == "double" else 1)
        return LawEquations(theta_hat=list(z), dz=list(-k * q * phi * ctx.s), z0=list(ctx.param("theta_hat0")))


def test_laws_that_differ_in_a_formula_or_a_discrete_setting_never_share_a_kernel():
    from adaptcomp.kernel.engine import kernel

    ref = ac.Reference("cos(t)")
    base = _Scaled()
    others = [_Scaled(formula="1 + x1**2"), _Scaled(shape="double")]
    same = _Scaled(gamma=5.0, theta_hat0=[1, 1, 1])
    k0 = kernel(assemble(CASE, CONTROL[2], base, ref)).digest
    assert kernel(assemble(CASE, CONTROL[2], same, ref)).digest == k0  # a number: the same kernel
    runs = [ac.simulate(CASE, CONTROL[2], law, ref, x0=[0.5, 0], t_end=1, dt=1e-3) for law in [base] + others]
    for law, res in zip(others, runs[1:]):
        assert law.structure() != base.structure()
        assert kernel(assemble(CASE, CONTROL[2], law, ref)).digest != k0
        assert not np.allclose(res.theta_hat, runs[0].theta_hat)
    assert "scaled_test_law" not in REGISTRY


def test_a_law_registers_itself_and_two_laws_cannot_share_a_name():
    from adaptcomp.laws.base import REGISTRY as R

    class Temporary(Law):
        name = "temporary_test_law"

        def equations(self, ctx):
            return LawEquations(theta_hat=list(ctx.param("theta_hat0")))

    try:
        assert R["temporary_test_law"] is Temporary
        with pytest.raises(TypeError, match="two update laws are named 'gradient'"):

            class Clash(Law):
                name = "gradient"

                def equations(self, ctx):
                    return LawEquations(theta_hat=[])

        assert R["gradient"] is ac.laws.Gradient

        class Unnamed(Law):  # no name: an abstract helper, not registered
            def equations(self, ctx):
                return LawEquations(theta_hat=[])

        assert Unnamed not in R.values()
    finally:
        R.pop("temporary_test_law", None)


@pytest.mark.parametrize("name", NAMES)
def test_a_law_with_V_states_V_and_V_prime_for_check(name):
    cls = REGISTRY[name]
    plant = CASE if applies(cls, CASE) else COULOMB
    eqs = assemble(plant, CONTROL[2], cls(), ac.Reference("cos(t)")).equations
    if eqs.V is not None:
        assert isinstance(eqs.V_text, str) and "theta_tilde" in eqs.V_text
        assert isinstance(eqs.Vdot, str) and eqs.Vdot.startswith("-")


@pytest.mark.parametrize("name", NAMES)
def test_a_law_starts_from_its_theta_hat0(name):
    cls = REGISTRY[name]
    plant = CASE if applies(cls, CASE) else COULOMB
    theta_hat0 = [0.2, -0.1, 0.4][: plant.r]
    # x(0) = x^d(0) = [1, 0.4]: e(0) = 0, so s(0) = 0 and sg's psi(0) = 0 too; x2(0) != 0, so Huang's g(x0) != 0
    ref = ac.Reference("cos(t) + 0.4*sin(t)")
    res = ac.simulate(plant, CONTROL[2], cls(theta_hat0=theta_hat0), ref, x0=[1.0, 0.4], t_end=0.01)
    assert np.allclose(res.theta_hat[0], theta_hat0, rtol=0, atol=1e-15)


def test_the_state_names_of_the_laws():
    names = {}
    for name, cls in REGISTRY.items():
        plant = CASE if applies(cls, CASE) else COULOMB
        names[name] = assemble(plant, CONTROL[2], cls(), ac.Reference("cos(t)")).state_names[2:]
    assert names["gradient"] == ["theta_hat1", "theta_hat2", "theta_hat3"]
    assert names["sg"] == ["int_phi_s1", "int_phi_s2", "int_phi_s3"]
    assert names["huang"] == ["z1", "z2", "z3"] and names["none"] == []
    assert all(names[n] == ["z1"] for n in ("friedland_park", "yazdizadeh_khorasani", "liao_chien"))


def test_a_user_law_may_use_the_time():
    """From the mutation run of loop.py (_build's t made None survived): ctx.t is the loop's time. A law
    whose estimate is theta_hat_i = z_i with z_i' = cos(t) and z(t0) = 0 is sin(t) - sin(t0) at every sample."""

    class Clock(Law, register=False):
        name = "clock_test_law"

        def equations(self, ctx):
            z = ctx.state("z", ctx.r)
            return LawEquations(theta_hat=list(z), dz=[sp.cos(ctx.t)] * ctx.r, z0=[sp.Integer(0)] * ctx.r)

    res = ac.simulate(CASE, CONTROL[2], Clock(), ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=2.0, dt=1e-3, t0=0.5)
    want = np.sin(res.time) - np.sin(0.5)
    assert np.allclose(res.theta_hat, want[:, None] * np.ones(3), rtol=0, atol=1e-12)


NO_MODIFICATION = {"sigma": None, "e_mod": None, "projection": None, "dead_zone": None}  # robust.py's settings
DEFAULTS = {  # each law's settings when none is given (the docstrings and docs/math.md state them)
    "friedland_park": {"alpha": 1.0, "mu": 1.0, "v_eps": 1e-4, "theta_hat0": None},
    "gradient": {"gamma": 1.0, "theta_hat0": None, **NO_MODIFICATION, "anti_windup": None},
    "huang": {"q": "1", "constants": {}, "theta_hat0": None, **NO_MODIFICATION},
    "liao_chien": {"g": "v", "k_min": 0.1, "k_max": 10.0, "v_max": 10.0, "constants": {}, "theta_hat0": None},
    "none": {"theta_hat0": None},
    "sg": {"gamma": 120.0, "gamma_p": 1.0, "theta_hat0": None, **NO_MODIFICATION, "anti_windup": None},
    "sg_design": {
        "aim": "lyapunov",
        "psi": "gamma_p*grad_w",
        "gamma": 120.0,
        "gamma_p": 1.0,
        "constants": {},
        "theta_hat0": None,
    },
    "yazdizadeh_khorasani": {"g": "v", "k_max": 10.0, "v_max": 10.0, "constants": {}, "theta_hat0": None},
}


def test_each_law_s_defaults_are_the_documented_ones():
    """From the mutation run of laws/gradient.py (gamma's default 1.0 made 2.0 survived)."""
    assert set(DEFAULTS) == set(REGISTRY)
    for name, want in DEFAULTS.items():
        got = REGISTRY[name]().get_params()
        assert got == want and all(type(got[k]) is type(v) for k, v in want.items()), name


@pytest.mark.parametrize("name", ["gradient", "sg", "huang"])
def test_a_modified_law_s_V_prime_says_the_modifications_add_terms(name):
    """From the mutation run of laws/gradient.py: V' names the modifications' terms exactly when some are
    present."""
    ref = ac.Reference("cos(t)")
    plain = assemble(CASE, CONTROL[2], REGISTRY[name](), ref).equations.Vdot
    modified = assemble(CASE, CONTROL[2], REGISTRY[name](sigma=0.1), ref).equations.Vdot
    assert "modifications" not in plain and plain.startswith("-")
    assert modified == plain + " + the modifications' terms (docs/math.md)"


RATE = 1  # a module constant a user's law reads (test_a_redefined_user_law_is_a_new_structure changes it)


def test_a_redefined_user_law_is_a_new_structure(monkeypatch):
    """A law class defined again with other equations (a notebook's cell run again) must not run the kernel
    of the old one: the class's code counts in its structure, with the numbers of its closure, of the module
    constants it reads and of its class attributes. theta_hat_i = z_i with z_i' = the rate: z(1) = the rate."""

    def law(rate=None, attr=1):
        class Mine(Law, register=False):
            name = "mine_test_law"
            scale = attr

            def equations(self, ctx):
                k = RATE if rate is None else rate
                z = ctx.state("z", ctx.r)
                return LawEquations(theta_hat=list(z), dz=[sp.Integer(k * self.scale)] * ctx.r,
                                    z0=[sp.Integer(0)] * ctx.r)  # fmt: skip

        return Mine()

    def final(lw):
        res = ac.simulate(CASE, CONTROL[2], lw, ac.Reference("cos(t)"), x0=[0.5, 0.0], t_end=1.0, dt=1e-3)
        return round(float(res.theta_hat[-1, 0]), 9)

    assert final(law(rate=1)) == 1.0
    assert final(law(rate=2)) == 2.0  # the closure's number
    assert final(law(attr=3)) == 3.0  # a class attribute
    monkeypatch.setitem(globals(), "RATE", 4)
    assert final(law()) == 4.0  # a module constant
    assert law(rate=2).structure() == law(rate=2).structure()  # the same code: one kernel

    def with_property(k):
        class Prop(Law, register=False):
            name = "prop_test_law"

            @property
            def rate(self):
                return k

            def equations(self, ctx):
                z = ctx.state("z", ctx.r)
                return LawEquations(theta_hat=list(z), dz=[sp.Integer(self.rate)] * ctx.r, z0=[sp.Integer(0)] * ctx.r)

        return Prop()

    assert final(with_property(5)) == 5.0 and final(with_property(6)) == 6.0  # a property's closure
    assert ac.laws.SpeedGradient().structure()[2] == ""  # adaptcomp's laws: the cache hashes its files


OUTER, INNER, TABLE, THING = 1.0, 2.0, tuple(range(64)), object()  # what _reads' law reads (test below)


def _countdown(k):  # a user's helper that calls itself: its code is read once
    return 0 if k <= 0 else _countdown(k - 1)


def _reads():
    class Reads(Law, register=False):
        name = "reads_test_law"

        def equations(self, ctx):
            z = ctx.state("z", ctx.r)
            rates = [sp.Float(INNER * (i + 1)) for i in range(ctx.r)]  # INNER only in a nested code object
            return LawEquations(theta_hat=list(z), dz=[OUTER * r + _countdown(2) + len(TABLE) * 0 for r in rates],
                                z0=[sp.Integer(0)] * ctx.r, derived={"thing": str(THING)})  # fmt: skip

    return Reads


def test_a_user_law_s_structure_counts_what_its_code_reads_and_no_more(monkeypatch):
    """user_code: the module constants a method reads, in its body or in a comprehension in it (a nested code
    object), the code of the user's helpers it calls (read once each, a recursive one too), and short
    sequences of numbers (64 at most: a long data table is not read on every call); not the objects that are
    not plain values (an object made anew, whose repr is its address, would make every call a new kernel)."""
    base = user_code(_reads())
    assert base == user_code(_reads()) != ""
    for name, value in [("OUTER", 1.5), ("INNER", 2.5), ("TABLE", tuple(range(1, 65)))]:
        with monkeypatch.context() as m:
            m.setitem(globals(), name, value)
            assert user_code(_reads()) != base, name
    with monkeypatch.context() as m:
        m.setitem(globals(), "THING", object())  # not a plain value: not read
        assert user_code(_reads()) == base
    with monkeypatch.context() as m:
        m.setitem(globals(), "TABLE", tuple(range(65)))  # 65 numbers: a data table, not read
        long = user_code(_reads())
        m.setitem(globals(), "TABLE", tuple(range(1, 66)))
        assert user_code(_reads()) == long
    with monkeypatch.context() as m:
        m.setitem(globals(), "TABLE", (1.0, object()))  # a sequence that holds an object: not a plain value
        mixed = user_code(_reads())
        m.setitem(globals(), "TABLE", (1.0, object()))
        assert user_code(_reads()) == mixed

    def _countdown_changed(k):
        return 0 if k <= 1 else _countdown_changed(k - 1)

    with monkeypatch.context() as m:
        m.setitem(globals(), "_countdown", _countdown_changed)  # the helper redefined: its code counts
        assert user_code(_reads()) != base

    def factory(k, fill=False):
        class Late(Law, register=False):
            name = "late_test_law"

            def equations(self, ctx):
                return later * k  # a closure cell still empty when the structure is read

        if fill:
            later = 1
        return Late

    assert factory.__code__.co_cellvars == ("k", "later")
    assert user_code(factory(1)) != user_code(factory(2))  # an empty cell is passed over, the filled one counts
    assert user_code(factory(1)) != user_code(factory(1, fill=True))
    holder = [object()]

    def with_object():
        obj = holder[0]

        class Holds(Law, register=False):
            name = "holds_test_law"

            def equations(self, ctx):
                return obj

        return Holds

    first = user_code(with_object())
    holder[0] = object()
    assert user_code(with_object()) == first  # a closure's object that is not a plain value: not read


def test_a_user_law_s_structure_counts_its_class_attributes_static_methods_and_mixins():
    """Two user classes that differ only in a class attribute, a static method's code, or a method of a
    user's mixin that comes after adaptcomp's classes in the MRO, are two structures."""

    def with_attr(k):
        class Attr(Law, register=False):
            name = "attr_test_law"
            scale = k

        return Attr

    assert user_code(with_attr(1)) != user_code(with_attr(3)) and user_code(with_attr(2)) == user_code(with_attr(2))

    def with_static(k):
        if k == 1:

            class Static(Law, register=False):
                @staticmethod
                def rate():
                    return 1

        else:

            class Static(Law, register=False):
                @staticmethod
                def rate():
                    return 2

        return Static

    assert user_code(with_static(1)) != user_code(with_static(2))

    def with_mixin(k):
        class Helper:
            def rate(self):
                return k if k == 1 else -k

        class Mixed(ac.laws.SpeedGradient, Helper, register=False):
            pass

        assert Mixed.__mro__.index(Helper) > Mixed.__mro__.index(Law)  # after adaptcomp's classes
        return Mixed

    assert user_code(with_mixin(1)) != user_code(with_mixin(2))


def test_a_user_law_s_initial_state_may_use_what_is_known_at_t0_and_no_more():
    """From the mutation run of loop.py (the z0 check and ctx.xd, 8 survivors): z0 may use x, x^d, x1d^(n),
    t, s, e, phi and the parameters; theta_hat, u or the law's own state are refused, named."""

    def law(z0_of):
        class Start(Law, register=False):
            name = "start_test_law"

            def equations(self, ctx):
                z = ctx.state("z", 1)
                theta_hat = [z[0]] + [sp.Integer(0)] * (ctx.r - 1)
                return LawEquations(theta_hat=theta_hat, dz=[sp.Integer(0)], z0=[z0_of(ctx)])

        return Start()

    def z0(z0_of):
        res = ac.simulate(CASE, CONTROL[2], law(z0_of), ac.Reference("cos(t)"), x0=[0.5, 0.25], t_end=0.502,
                          t0=0.5)  # fmt: skip
        return float(res.z[0, 0])

    x1, x2, xd1, xd2 = 0.5, 0.25, np.cos(0.5), -np.sin(0.5)
    e1, e2 = x1 - xd1, x2 - xd2
    P = CONTROL[2].P(2)
    assert z0(lambda ctx: ctx.x[0] + 10 * ctx.x[1]) == x1 + 10 * x2
    assert z0(lambda ctx: ctx.xd[0] + 10 * ctx.xd[1]) == pytest.approx(xd1 + 10 * xd2, abs=1e-15)
    assert z0(lambda ctx: ctx.e[1]) == pytest.approx(e2, abs=1e-15)
    assert z0(lambda ctx: ctx.s) == pytest.approx(P[1, 0] * e1 + P[1, 1] * e2, abs=1e-15)
    assert z0(lambda ctx: ctx.phi[1] + ctx.t) == pytest.approx(x1 + 0.5, abs=1e-15)
    for bad, names in [(lambda ctx: ctx.u, "['u']"), (lambda ctx: ctx.theta_hat[0] + ctx.u, "['theta_hat1', 'u']")]:
        with pytest.raises(ContractError, match=re.escape(f"law start_test_law: z0[0] uses {names}, which are not "
                                                          "known at t0")):  # fmt: skip
            z0(bad)


def test_a_user_law_that_miscounts_its_equations_is_refused_whichever_it_miscounts():
    """From the mutation run of loop.py (the `or`s of the count check made `and`): one wrong count alone, of
    the derivatives, the initial values or the estimates, is refused with all three counts."""

    def law(n_dz, n_z0, n_theta):
        class Miscount(Law, register=False):
            name = "miscount_test_law"

            def equations(self, ctx):
                z = ctx.state("z", 1)
                return LawEquations(theta_hat=[z[0]] * n_theta, dz=[sp.Integer(0)] * n_dz, z0=[sp.Integer(0)] * n_z0)

        return Miscount()

    for counts in [(2, 1, 3), (1, 0, 3), (1, 1, 2)]:
        with pytest.raises(ContractError, match=re.escape(
            f"law miscount_test_law: its equations give {counts[2]} estimates, {counts[0]} derivatives and "
            f"{counts[1]} initial values, but it declared 1 states and the basis has 3 functions"
        )):  # fmt: skip
            assemble(CASE, CONTROL[2], law(*counts), ac.Reference("cos(t)"))
    assert assemble(CASE, CONTROL[2], law(1, 1, 3), ac.Reference("cos(t)")).n_z == 1


def test_a_law_s_structure_counts_its_texts_formulas_and_parts():
    """From the mutation run of laws/base.py (structural_part): a list of texts, a sympy formula and an object
    among a law's attributes are structure (their values count), a list of numbers is one number."""
    from adaptcomp.laws.base import structural_part

    class Part:
        def __init__(self, text):
            self.text = text

        def __repr__(self):
            return "part"

    class OtherPart(Part):
        pass

    x = sp.Symbol("x")
    assert structural_part(["x1", "x2"]) == ("x1", "x2") != structural_part(["x1", "x1**2"])
    assert structural_part(["x1", 2.0]) == ("x1", "#") and structural_part([1.0, 2.0]) == "#"
    assert structural_part(x**2) == sp.srepr(x**2) != structural_part(x**3)
    assert structural_part(Part("a")) == ("test_a_law_s_structure_counts_its_texts_formulas_and_parts.<locals>.Part",
                                          "part") != structural_part(OtherPart("a"))  # fmt: skip


def test_assembling_with_something_else_than_a_realism_names_it():
    """From the mutation run of loop.py (check_parts' realism)."""
    with pytest.raises(InputError, match=r"^realism must be an adaptcomp.realism.Realism, got str$") as err:
        assemble(CASE, CONTROL[2], ac.laws.SpeedGradient(), ac.Reference("cos(t)"), "ideal")
    assert err.value.field == "realism"


def test_the_same_structure_is_assembled_once():
    """From the mutation run of loop.py (the memo of assembled loops disabled survived: it only costs time): a
    second assembly of the same structure, with other numbers, is the same loop object, whose kernels are
    kept on it; another structure is another loop."""
    ref = ac.Reference("cos(t)")
    first = assemble(CASE, CONTROL[2], ac.laws.SpeedGradient(gamma=120), ref)
    again = assemble(ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.6, 0.2, 0.1]), CONTROL[2],
                     ac.laws.SpeedGradient(gamma=5), ref)  # fmt: skip
    assert again is first
    assert assemble(CASE, CONTROL[2], ac.laws.SpeedGradient(gamma=120, sigma=0.1), ref) is not first


def test_sg_shows_its_derived_signals():
    """From the mutation run of laws/sg.py (its `derived`, what `adaptcomp check` prints, dropped survived)."""
    eqs = assemble(CASE, CONTROL[2], ac.laws.SpeedGradient(), ac.Reference("cos(t)")).equations
    assert eqs.derived == {"psi": "Gamma_P phi(x) s", "grad_w": "phi(x) s"}


def test_a_gamma_p_of_the_wrong_size_is_named():
    """From the mutation run of laws/sg.py (the field of gamma_p's check against the plant)."""
    with pytest.raises(InputError) as err:
        ac.simulate(CASE, CONTROL[2], ac.laws.SpeedGradient(gamma_p=[1.0, 1.0]), ac.Reference("cos(t)"),
                    x0=[0.5, 0.0], t_end=0.01)  # fmt: skip
    assert err.value.field == "gamma_p" and str(err.value).startswith("gamma_p")
