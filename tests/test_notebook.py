"""examples/quickstart.ipynb runs as it stands (nbclient, a fresh kernel): it flies dense_gap, shows
the video and the plots inline and reads the metrics."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "quickstart.ipynb"


@pytest.mark.slow
def test_the_quickstart_notebook_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("PYTHONPATH", str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.setenv("MUJOCO_GL", "egl")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")  # committed without outputs
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    html = "".join(o.get("data", {}).get("text/html", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert html.count('<video') == 1 and "data:video/mp4;base64," in html  # run.show(): the run's own mp4
    assert html.count("<img") == 3 + 3  # three frames, three plots
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "reached" in text and "contacts                   0" in text
    out = tmp_path / "runs" / "quickstart"
    assert {"video.mp4", "scenario.toml", "provenance.json", "clearance.png"} <= {p.name for p in out.iterdir()}
