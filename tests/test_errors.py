"""Every InputError the library raises knows the field it is about (``InputError.field``).

A static check over the source: each ``raise`` of an InputError class passes ``field=``,
except inside the checks of ``_validate`` (their decorator stamps the field) and the formula
parser (each caller names the formula's field).  Scenario and sweep files key their messages
by this field, so an error without one would be reported under the wrong key.
"""

import ast
from pathlib import Path

import adaptcomp as ac
from adaptcomp.files.scenario import ScenarioError, loads, packaged

SRC = Path(ac.__file__).parent
ERRORS = {"InputError", "FormulaError", "DerivationError", "NotApplicable"}
STAMPED = {("_validate.py", None), ("expr.py", "parse")}  # the field is set by the decorator / by each caller


def test_every_raise_of_an_input_error_names_its_field():
    missing = []
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            if (path.name, None) in STAMPED or (path.name, fn.name) in STAMPED:
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                    f = node.exc.func
                    name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", "")
                    if name in ERRORS and not any(k.arg == "field" for k in node.exc.keywords):
                        missing.append(f"{path.relative_to(SRC)}:{node.lineno} ({fn.name})")
    assert not missing, "raises without field=: " + ", ".join(missing)


BASE = packaged("yoo-yang-2005").read_text()


def key_of(text: str) -> str:
    try:
        loads(text, file="s.toml")
    except ScenarioError as exc:
        return exc.key
    raise AssertionError("no error")


def test_constants_are_reported_under_their_own_dotted_key():
    ref = BASE.replace('x1d = "cos(t)"', 'x1d = "a*cos(t)"\nconstants = {a = "x"}')
    assert key_of(ref) == "reference.constants.a"
    plant = BASE.replace("x0 = [0.5, 0.0]", "x0 = [0.5, 0.0]\nconstants = {x1 = 2.0}")
    assert key_of(plant) == "plant.constants.x1"
    huang = BASE.replace('q = "1"', 'q = "1"\nconstants = {t = 1.0}')
    assert key_of(huang) == "laws[1].constants.t"
    assert key_of(BASE.replace('x1d = "cos(t)"', 'x1d = "cos(x1)"')) == "reference.x1d"
    assert (
        key_of(BASE.replace("gains = [10.0, 5.0]", "gains = [10.0, 5.0]\nQ = [[1.0, 2.0], [2.0, 1.0]]")) == "control.Q"
    )
    assert key_of(BASE.replace("t_end = 10.0", "t_end = -1.0")) == "simulation.t_end"
    assert key_of(BASE.replace("after = 1.5", "after = true")) == "metrics.after"
