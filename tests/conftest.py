import os

import pytest
from hypothesis import settings

import adaptcomp as ac

# Property tests: deterministic by default, so that CI on a clean clone meets the same examples every
# time; HYPOTHESIS_PROFILE=explore draws many fresh random examples, to search for new failures.
settings.register_profile("ci", max_examples=10, derandomize=True, database=None, deadline=None)
settings.register_profile("explore", max_examples=200, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

CASE_THETA = [0.3, 0.1, 0.3]


@pytest.fixture(autouse=True)
def _fresh_loops_under_mutation_testing(monkeypatch):
    """Under `make mutation` (mutmut sets MUTANT_UNDER_TEST) every test assembles its loops anew.

    The in-process memo of assembled loops and loaded kernels (and simulate's kept preparations of
    its parts) would otherwise hand a mutant the loop that unmutated code built earlier in the same
    process, and the mutant would survive untested.  A mutant that changes the generated code
    changes the source's hash, so the kernels on disk are safe; but the C backend's index finds a
    kernel by the structure of the parts and the hash of adaptcomp's files, which mutmut's
    trampolines leave the same for every mutant: each mutant gets its own index, so that its
    kernels are generated from its own code.  And its own kernel cache folder: the tenth session's
    run found 7 mutants of the anti-windup (one removed it whole) reported as survivors while the
    suite kills them with an empty cache, the shared folder's kernels standing in for theirs.
    """
    mutant = os.environ.get("MUTANT_UNDER_TEST")
    if mutant:
        import importlib
        import re
        import tempfile
        from pathlib import Path

        folder = Path(tempfile.gettempdir()) / "adaptcomp-mutants"
        folder.mkdir(mode=0o700, exist_ok=True)
        (folder / re.sub(r"[^\w.-]", "_", mutant)).mkdir(mode=0o700, exist_ok=True)
        monkeypatch.setenv("ADAPTCOMP_CACHE_DIR", str(folder / re.sub(r"[^\w.-]", "_", mutant)))

        from adaptcomp.kernel import _memo, cbackend, lanes

        importlib.import_module("adaptcomp.simulate")._PREPARED.clear()  # simulate's kept preparations, too
        _memo.clear()  # the loops, their generated blocks and their loaded kernels
        index = cbackend.index
        monkeypatch.setattr(cbackend, "index", lambda s, method, opts, folder: index((s, mutant), method, opts, folder))
        lindex = lanes.index  # the lane libraries' index, the same way
        monkeypatch.setattr(lanes, "index", lambda s, m, opts, folder, n: lindex((s, mutant), m, opts, folder, n))
    yield


@pytest.fixture(scope="session")
def case():
    """The paper's case study (Section IV, docs/math.md)."""
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=CASE_THETA)
    return {
        "plant": plant,
        "control": ac.LinearizingControl(gains=[10, 5]),
        "reference": ac.Reference("cos(t)"),
        "x0": [0.5, 0.0],
    }
