import pytest

import adaptcomp as ac

CASE_THETA = [0.3, 0.1, 0.3]


@pytest.fixture(scope="session")
def case():
    """The paper's case study (Section IV, design/math.md)."""
    plant = ac.Plant(order=2, basis=["sign(x2)", "x1", "x2"], theta=CASE_THETA)
    return {"plant": plant, "control": ac.LinearizingControl(gains=[10, 5]),
            "reference": ac.Reference("cos(t)"), "x0": [0.5, 0.0]}

