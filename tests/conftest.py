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
