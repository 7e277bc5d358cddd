"""The tutorial notebooks run top to bottom (nbclient, a fresh kernel each), writing only to a temp folder.

Each notebook writes its files to ``$MODULAR_PKM_OUT`` (else a new temp folder);
the executed copy is kept in the same temp folder, never in the repository.
"""
from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

#: files each notebook must leave in its output folder
EXPECTED = {
    "01_assemble_and_view": ["my_robot.yaml", "my_robot/robot.urdf", "my_robot.png", "my_robot.html",
                             "my_robot_poses.html"],
    "02_paper_calibration": ["measurements.csv", "calibration.png", "calibrated/robot.urdf",
                             "actual/robot.urdf", "nominal_vs_calibrated.html", "calibration_report.html"],
    "03_design_new_leg": ["rrrs_elbow.yaml", "rrrs_elbow/robot.urdf", "rrrs_elbow.html", "rrrs_elbow_poses.html",
                          "picked_prr.yaml", "picked_prr/robot.urdf", "picked_prr_calibrated.urdf",
                          "picked_prr.html"],
}

#: notebooks that must show figures inline (image/png outputs: the robot's picture, the calibration figure)
FIGURES = {"01_assemble_and_view": 1, "02_paper_calibration": 1, "03_design_new_leg": 1}

#: what earlier texts described and the viewer does not draw (the look changed; the texts must follow)
STALE_WORDS = ["purple", "orange ghost", "red balls", "green balls", "Open Controls"]


def test_every_notebook_is_tested():
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == sorted(EXPECTED)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_notebook_runs(name, tmp_path, monkeypatch):
    out = tmp_path / "out"
    monkeypatch.setenv("MODULAR_PKM_OUT", str(out))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    nbformat.write(nb, tmp_path / f"{name}.executed.ipynb")
    for rel in EXPECTED[name]:
        assert (out / rel).exists(), f"{name} did not write {rel}"
    # every code cell ran and none left an error output
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code)
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    # the views displayed inline: a meshcat page in an iframe
    html = [o for c in code for o in c.outputs if "text/html" in o.get("data", {})]
    assert any("MeshCat.Viewer" in o["data"]["text/html"] for o in html)
    # the figures displayed inline: decodable PNGs of a real size, not "<Figure size ...>" text
    import base64
    import io

    from PIL import Image

    pngs = [o["data"]["image/png"] for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(pngs) >= FIGURES[name], f"{name}: {len(pngs)} inline images"
    for png in pngs:
        w, h = Image.open(io.BytesIO(base64.b64decode(png))).size
        assert w > 400 and h > 300
    assert not [o for c in code for o in c.outputs
                if "<Figure size" in o.get("data", {}).get("text/plain", "") and "image/png" not in o.get("data", {})]


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_notebook_texts_describe_what_is_drawn(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    text = " ".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert [w for w in STALE_WORDS if w.lower() in text.lower()] == []
