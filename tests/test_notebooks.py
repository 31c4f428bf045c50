"""The example notebooks run from top to bottom (their last cells assert what they show), so they never rot."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="the notebook tests need the test extras (nbformat, nbclient)")
nbclient = pytest.importorskip("nbclient", reason="the notebook tests need the test extras (nbformat, nbclient)")

NOTEBOOKS = sorted((Path(__file__).parent.parent / "examples" / "notebooks").glob("*.ipynb"))


def test_there_are_two_notebooks():
    assert [p.name for p in NOTEBOOKS] == ["own-plant-and-sweep.ipynb", "paper-in-ten-cells.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_the_notebook_runs_and_shows_figures(path):
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 1  # a returned Figure is shown as an image, no plt.show() needed


def test_the_pendulum_notebook_builds_its_scenario_from_objects():
    """Issue 30: the study is Scenario.build(...) of the objects the notebook made, not a TOML string."""
    path = next(p for p in NOTEBOOKS if p.stem == "own-plant-and-sweep")
    code = "\n".join(c.source for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code")
    assert "Scenario.build(" in code and "from adaptcomp.files.scenario import Scenario" in code
    assert "[plant]" not in code and "write_text" not in code and "tempfile" not in code
    generator = (path.parent / "make_notebooks.py").read_text()
    assert "Scenario.build(pendulum, gains" in generator and "[plant]" not in generator
