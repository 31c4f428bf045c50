"""The three caches on simulate's path (docs/design.md, "Caches"): a test per layer per kind of change.

(1) ``simulate._PREPARED``, a call's checked and packed parts by their ids and a snapshot of their state;
(2) ``adaptcomp._memo.STRUCTURES``, the loop and its kernels by structure, in the process;
(3) the kernel cache on disk (``index_*.txt`` -> ``kernel_*.so``, ``kernel_*.py`` and numba's files).

A number changed must not rebuild a kernel but must change the result; a structure changed must give another
kernel; an edit of adaptcomp's own source invalidates the disk's index; a damaged file heals.  ``tests/
test_prepared.py`` holds layer 1's snapshot to every kind of change in place; ``tests/test_cbackend.py``,
``tests/test_engine.py`` and ``tests/test_faults.py`` hold new processes and damaged files of layer 3.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import adaptcomp as ac
from adaptcomp import cbackend, codegen, engine
from adaptcomp.kernel._memo import STRUCTURES
from adaptcomp.kernel.loop import assemble, assemble_with_values
from adaptcomp.settings import CodegenOptions

SIM = importlib.import_module("adaptcomp.simulate")  # the module (adaptcomp.simulate is the function)
CASE = ["sign(x2)", "x1", "x2"]
RUN = dict(x0=[0.5, 0.0], t_end=0.5, dt=1e-3)
needs_cc = pytest.mark.skipif(cbackend.compiler() is None, reason="no C compiler (cc): the C backend is not built")


def parts(theta=(0.3, 0.1, 0.3), q="1"):
    """New part objects every time (so layer 1 never finds them)."""
    return (ac.Plant(2, CASE, list(theta)), ac.LinearizingControl(gains=[10, 5]), ac.laws.Huang(q=q),
            ac.Reference("cos(t)"))  # fmt: skip


def same_run(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("time", "x", "z", "u", "theta_hat"))


def ids(p) -> tuple:
    return tuple(map(id, (*p, None, None, None, None)))


@pytest.fixture
def built(monkeypatch):
    """Counts what is generated (sympy's code printing), loaded (a kernel made: from the disk or anew) and
    compiled (a C compiler run)."""
    seen = {"generated": 0, "loaded": 0, "compiled": 0}

    def count(module, name, what):
        f = getattr(module, name)

        def wrapped(*a, **kw):
            seen[what] += 1
            return f(*a, **kw)

        monkeypatch.setattr(module, name, wrapped)

    count(codegen, "kernel_blocks", "generated")
    count(engine, "Kernel", "loaded")
    count(cbackend, "_compile", "compiled")
    return seen


NONE = {"generated": 0, "loaded": 0, "compiled": 0}


@pytest.fixture
def new_process(monkeypatch, tmp_path):
    """This process as a new one with an empty kernel cache at tmp_path would be: no entry, no preparation.
    Calling it empties them again (another new process on the same cache); what they held is put back after."""
    monkeypatch.setenv("ADAPTCOMP_CACHE_DIR", str(tmp_path))
    kept, prepared = dict(STRUCTURES), dict(SIM._PREPARED)

    def again():
        STRUCTURES.clear()
        SIM._PREPARED.clear()

    again()
    yield again
    again()
    STRUCTURES.update(kept)
    SIM._PREPARED.update(prepared)


# -- layer 1: simulate's prepared call ---------------------------------------------------------------


def test_prepared_a_number_changed_in_place_keeps_the_kernel_and_changes_the_result(built):
    p = parts()
    a = ac.simulate(*p, **RUN)
    prep = SIM._PREPARED[ids(p)]
    k = engine.kernel_for(prep.loop)
    built.update(NONE)
    p[0].theta[1] = 0.4  # in place: the snapshot sees it
    b = ac.simulate(*p, **RUN)
    assert SIM._PREPARED[ids(p)] is not prep and SIM._PREPARED[ids(p)].loop is prep.loop  # prepared again
    assert engine.kernel_for(prep.loop) is k and b.info["kernel"] == a.info["kernel"] == k.digest
    assert built == NONE
    assert not same_run(a, b) and same_run(b, ac.simulate(*parts(theta=(0.3, 0.4, 0.3)), **RUN))


def test_prepared_a_structure_changed_in_place_is_another_kernel():
    p = parts()
    a = ac.simulate(*p, **RUN)
    prep = SIM._PREPARED[ids(p)]
    p[2].q = "1 + x1**2"  # the law's gain formula: another structure
    b = ac.simulate(*p, **RUN)
    assert SIM._PREPARED[ids(p)].loop is not prep.loop and b.info["kernel"] != a.info["kernel"]
    fresh = ac.simulate(*parts(q="1 + x1**2"), **RUN)
    assert fresh.info["kernel"] == b.info["kernel"] and same_run(b, fresh) and not same_run(a, b)


# -- layer 2: the loop and its kernels by structure, in the process ------------------------------------


def test_memo_other_numbers_are_the_same_entry_and_kernels_and_another_result(built):
    a = ac.simulate(*parts(), **RUN)
    loop = assemble(*parts())
    entry = engine.entry(loop)
    kernels = dict(entry.kernels)
    built.update(NONE)
    b = ac.simulate(*parts(theta=(0.6, 0.2, 0.1)), **RUN)  # new objects: layer 1 misses
    assert assemble(*parts(theta=(0.6, 0.2, 0.1))) is loop and STRUCTURES[loop.structure] is entry
    assert entry.kernels.keys() == kernels.keys() and all(entry.kernels[key] is k for key, k in kernels.items())
    assert built == NONE
    assert b.info["kernel"] == a.info["kernel"] and not same_run(a, b)


def test_memo_another_structure_is_another_entry_and_kernel():
    a = ac.simulate(*parts(), **RUN)
    b = ac.simulate(*parts(q="2 + x2**2"), **RUN)
    la, lb = assemble(*parts()), assemble(*parts(q="2 + x2**2"))
    assert la is not lb and engine.entry(la) is not engine.entry(lb) and engine.entry(la).loop is la
    assert a.info["kernel"] != b.info["kernel"]
    assert not {id(k) for k in engine.entry(la).kernels.values()} & {id(k) for k in engine.entry(lb).kernels.values()}


def test_memo_another_method_or_options_is_another_kernel_of_the_same_entry():
    loop = assemble(*parts())
    plain = CodegenOptions(cse=False)
    ks = [engine.kernel_for(loop, "rk4"), engine.kernel_for(loop, "heun"), engine.kernel_for(loop, "rk4", plain)]
    entry = engine.entry(loop)
    opts = engine.default_options()
    keys = [("rk4", opts, ks[0].backend), ("heun", opts, ks[1].backend), ("rk4", plain, ks[2].backend)]
    assert [entry.kernels[key] for key in keys] == ks and len({k.digest for k in ks}) == 3
    assert entry.blocks.keys() <= {key[:2] for key in entry.kernels}  # generated unless the disk's index had them
    assert engine.kernel_for(loop, "heun") is ks[1]  # kept


def test_memo_a_healed_kernel_replaces_itself_in_its_entry(new_process, monkeypatch, capsys):
    """A numba kernel whose machine code cannot be loaded is removed, loaded again, and put in its place."""
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "numba")
    loop, values = assemble_with_values(*parts())
    k = engine.kernel_for(loop)
    key = ("rk4", engine.default_options(), "numba")
    calls = []

    def first(m):
        calls.append(m)
        if len(calls) == 1:
            raise EOFError("a truncated cache entry")
        m.refs(0.0, loop.pack(values), np.empty(len(loop.ref_assignments)))  # compiles refs alone

    healed = engine.guarded(k, loop, first)
    assert healed is not k and engine.entry(loop).kernels[key] is healed and healed.digest == k.digest
    assert calls[1] is healed.module is not k.module and k not in engine.entry(loop).kernels.values()
    assert capsys.readouterr().err.count("could not be loaded") == 1
    assert engine.kernel_for(loop) is healed


# -- layer 3: the kernel cache on disk (the C backend's; numba's new process: tests/test_engine.py) -----------


@needs_cc
def test_disk_other_numbers_in_a_new_process_load_the_kernel(new_process, monkeypatch, built):
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    a = ac.simulate(*parts(), **RUN)
    assert built == {"generated": 1, "loaded": 1, "compiled": 1}
    new_process()
    built.update(NONE)
    b = ac.simulate(*parts(theta=(0.6, 0.2, 0.1)), **RUN)
    assert built == {"generated": 0, "loaded": 1, "compiled": 0}  # through the index: no sympy, no compiler
    assert b.info["kernel"] == a.info["kernel"] and not same_run(a, b)
    new_process()
    assert same_run(ac.simulate(*parts(), **RUN), a)


@needs_cc
def test_disk_another_structure_in_a_new_process_is_another_kernel_file(new_process, tmp_path, monkeypatch, built):
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    a = ac.simulate(*parts(), **RUN)
    new_process()
    built.update(NONE)
    b = ac.simulate(*parts(q="3 + x1**2"), **RUN)
    assert built == {"generated": 1, "loaded": 1, "compiled": 1} and a.info["kernel"] != b.info["kernel"]
    names = sorted(f"kernel_{r.info['kernel']}.so" for r in (a, b))
    assert sorted(p.name for p in tmp_path.glob("kernel_*.so")) == names
    assert len(list(tmp_path.glob("index_*.txt"))) == 2


@needs_cc
def test_disk_a_damaged_checksum_or_index_heals(new_process, tmp_path, monkeypatch, capsys, built):
    monkeypatch.setenv("ADAPTCOMP_BACKEND", "c")
    a = ac.simulate(*parts(), **RUN)
    (sums,) = tmp_path.glob("kernel_*.so.sha256")
    sums.write_text("0" * 64)  # the library no longer matches its checksum
    new_process()
    built.update(NONE)
    b = ac.simulate(*parts(), **RUN)
    assert built == {"generated": 1, "loaded": 1, "compiled": 1} and same_run(a, b)
    assert capsys.readouterr().err.count("changed or damaged") == 1
    (index,) = tmp_path.glob("index_*.txt")
    index.write_text("0123456789abcdef0123")  # a digest of no kernel on disk
    new_process()
    built.update(NONE)
    c = ac.simulate(*parts(), **RUN)
    assert built == {"generated": 1, "loaded": 1, "compiled": 0} and same_run(a, c) and not capsys.readouterr().err
    assert index.read_text() == a.info["kernel"]  # healed: the next process needs no sympy again


EDITED = textwrap.dedent("""
    import json
    import adaptcomp as ac
    from adaptcomp.kernel._memo import STRUCTURES
    res = ac.simulate(ac.Plant(2, ["sign(x2)", "x1", "x2"], [0.3, 0.1, 0.3]), ac.LinearizingControl(gains=[10, 5]),
                      ac.laws.SpeedGradient(gamma=120), ac.Reference("cos(t)"), x0=[0.5, 0], t_end=1, dt=1e-3)
    (entry,) = STRUCTURES.values()
    (k,) = entry.kernels.values()
    print(json.dumps({"compiled": k.module.compiled, "generated": bool(entry.blocks), "digest": k.digest,
                      "x": res.x[-1].tolist(), "file": ac.__file__}))
""")


@needs_cc
def test_disk_an_edit_of_adaptcomp_s_source_is_another_index(tmp_path):
    """The index names a structure's kernel for this adaptcomp's code: an edit anywhere in the package is a miss
    there (the source is generated again), and a kernel is compiled again only if its own source changed."""
    src = tmp_path / "src"
    shutil.copytree(Path(ac.__file__).parent, src / "adaptcomp", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    env = {**os.environ, "ADAPTCOMP_CACHE_DIR": str(cache), "ADAPTCOMP_BACKEND": "c", "PYTHONPATH": str(src)}

    def process() -> dict:
        out = subprocess.run([sys.executable, "-c", EDITED], env=env, capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, again = process(), process()
    assert first["file"].startswith(str(src)) and first["compiled"] and first["generated"]
    assert not again["compiled"] and not again["generated"]
    with open(src / "adaptcomp" / "kernel" / "metrics.py", "a") as fh:
        fh.write("\n# an edit that changes no generated code\n")
    edited = process()
    assert edited["generated"] and not edited["compiled"] and edited["digest"] == first["digest"]
    template = src / "adaptcomp" / "kernel" / "kernel_template.c"
    template.write_text(template.read_text() + "\n/* an edit of the kernel's own source */\n")
    rebuilt = process()
    assert rebuilt["generated"] and rebuilt["compiled"] and rebuilt["digest"] != first["digest"]
    assert len(list(cache.glob("index_*.txt"))) == 3 and len(list(cache.glob("kernel_*.so"))) == 2
    assert first["x"] == again["x"] == edited["x"] == rebuilt["x"]


# -- the one call path of integrate ----------------------------------------------------------------------


@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_a_kernels_first_run_is_its_later_runs_bit_for_bit(new_process, sampled):
    """The first call of a kernel (guarded, then sealed) runs the same kernel functions as every later one."""
    kw = dict(controller=ac.Sampled(ts=2e-3, substeps=4), model=ac.Model(CASE, [0.3, 0.1, 0.3])) if sampled else {}
    p = parts()
    first = ac.simulate(*p, **RUN, **kw)
    assert first.info["first_call_seconds"] is not None
    second = ac.simulate(*p, **RUN, **kw)
    assert second.info["kernel"] == first.info["kernel"] and same_run(first, second)


def test_a_structure_key_hashes_once_and_travels_without_its_hash():
    """The in-process memo's key caches its hash; pickled (to a worker), it leaves the hash behind, since another
    process hashes texts with another seed."""
    import pickle

    from adaptcomp.kernel._memo import Key

    k = Key(("plant", ("sign(x2)", "x1"), 2))
    assert hash(k) == hash(tuple(k)) and k.__dict__["hash"] == hash(k)
    back = pickle.loads(pickle.dumps(k))
    assert back == k and type(back) is Key and "hash" not in back.__dict__ and hash(back) == hash(k)
