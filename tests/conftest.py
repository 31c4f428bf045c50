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
def _fresh_loops_under_mutation_testing():
    """Under `make mutation` (mutmut sets MUTANT_UNDER_TEST) every test assembles its loops anew.

    The in-process memo of assembled loops and loaded kernels would otherwise hand a mutant the
    loop that unmutated code built earlier in the same process, and the mutant would survive
    untested.  (A mutant that changes the generated code changes its hash, so the disk cache of
    kernels is safe.)
    """
    if os.environ.get("MUTANT_UNDER_TEST"):
        from adaptcomp import engine, loop

        loop._MEMO.clear()
        engine._LOADED.clear()
        engine._BLOCKS.clear()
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
