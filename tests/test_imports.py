"""The package has no import cycles: its modules' imports form a DAG.

Function-level imports count (a lazy import can hide a cycle), except in ``cli.py`` and ``commands.py``,
which import what a command needs when it runs (start-up time) and which only the command
imports; imports under ``if TYPE_CHECKING:`` do not run and are left out.  The version
comes from ``_version``, not from the half-imported package.
"""

import ast
from pathlib import Path

import adaptcomp

SRC = Path(adaptcomp.__file__).parent


def module_name(path: Path) -> str:
    parts = ["adaptcomp", *path.relative_to(SRC).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, name: str, modules) -> set[str]:
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for n in ast.walk(node))
    top = {id(n) for n in tree.body}
    out = set()
    for node in ast.walk(tree):
        if id(node) in skipped or (path.name in ("cli.py", "commands.py") and id(node) not in top):
            continue
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.split(".")
            base = base[: len(base) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
            for a in node.names:  # `from pkg import mod` imports the module; `from mod import name` the module
                out.add(f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("adaptcomp"))
    return out


def test_no_import_cycles():
    modules = {module_name(p): p for p in SRC.rglob("*.py")}
    graph = {m: {t for t in imports(p, m, modules) if t in modules and t != m} for m, p in modules.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in graph[m]:
            if state.get(t) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(t) :] + [t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_import_adaptcomp_loads_nothing_heavy():
    """`import adaptcomp` loads no numpy, sympy, scipy, numba, matplotlib, pandas or pyarrow: each is
    imported by the first part that needs it (PEP 562 lazy attributes), and every public name resolves."""
    import subprocess
    import sys

    code = (
        "import sys, adaptcomp as ac\n"
        "heavy = [m for m in ('numpy', 'sympy', 'scipy', 'numba', 'matplotlib', 'pandas', 'pyarrow', 'dask')\n"
        "         if m in sys.modules]\n"
        "print(heavy)\n"
        "missing = [n for n in ac.__all__ if getattr(ac, n, None) is None]\n"
        "import adaptcomp.sweep.axes, adaptcomp.simulate\n"
        "print(missing, ac.sweep.__module__, ac.simulate.__module__, ac.simulate.__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "[]"
    # the functions, even after their modules were imported
    assert out[1] == "[] adaptcomp.sweep adaptcomp.simulate simulate"


def test_the_layout_names_every_module_of_each_subpackage_once():
    """adaptcomp.LAYOUT is the package's map: each subpackage's modules, every one listed, none twice."""
    names = [m for group in adaptcomp.LAYOUT.values() for m in group]
    assert len(names) == len(set(names))
    for group, modules in adaptcomp.LAYOUT.items():
        found = {p.stem for p in (SRC / group).glob("*.py")} - {"__init__"}
        assert found == set(modules), group
        assert not {p.stem for p in SRC.glob("*.py")} & set(modules)  # and none left at the top


def test_a_module_by_its_flat_name_is_the_module_where_it_lives_with_its_own_spec():
    """``import adaptcomp.design`` (the flat layout's name) gives adaptcomp.studies.design itself; its spec stays
    its own, so a relative import inside it raises no ImportWarning (__package__ != __spec__.parent)."""
    import subprocess
    import sys

    code = (
        "import warnings; warnings.simplefilter('error')\n"
        "import adaptcomp.design as d, adaptcomp.studies.design as s, adaptcomp.export as e\n"
        "assert d is s and d.__spec__.name == 'adaptcomp.studies.design' and e.__name__ == 'adaptcomp.deploy.export'\n"
        "from adaptcomp.loop import assemble\n"
        "import adaptcomp as ac\n"
        "ac.check_design(ac.laws.SpeedGradientDesign(aim='e1**2 + e2**2'), ac.Plant(2, ['x1'], [1.0]),\n"
        "                ac.LinearizingControl(gains=[10, 5]), refuse=False)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
