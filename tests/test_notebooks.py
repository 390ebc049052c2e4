"""Every notebook runs top to bottom at a small size (its code cells, in order, in one
namespace; JAXFSI_NOTEBOOK_SMALL=1 selects the size)."""

import json
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("JAXFSI_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("JAXFSI_NOTEBOOK_OUT", str(tmp_path / "out"))
    monkeypatch.chdir(tmp_path)
    nb = json.loads(path.read_text())
    ns: dict = {}
    cells = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert cells
    for cell in cells:
        exec(compile("".join(cell["source"]), f"{path.name}", "exec"), ns)
    import matplotlib.pyplot as plt

    plt.close("all")


def test_there_are_notebooks():
    assert {p.name for p in NOTEBOOKS} >= {
        "01_shock_1d.ipynb",
        "02_multistep.ipynb",
        "03_identify_1d.ipynb",
        "04_identify_plate.ipynb",
        "05_elastic_wall.ipynb",
        "06_sweep.ipynb",
    }
