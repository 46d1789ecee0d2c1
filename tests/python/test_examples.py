"""The Python examples and the notebook run (the notebook's code cells in order in one
namespace, as Jupyter would; Debian 12's python3 has no nbformat/nbclient installed)."""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.environ.get("SYLVA_SOURCE_DIR") or os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def test_state_estimation_example(tmp_path):
    png = tmp_path / "estimation.png"
    p = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "python", "state_estimation.py"), "--png",
                        str(png)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "safe stop" in p.stdout
    assert png.stat().st_size > 5000


def test_mission_notebook_runs(tmp_path, monkeypatch):
    nb = json.load(open(os.path.join(ROOT, "examples", "notebooks", "mission.ipynb")))
    assert nb["nbformat"] == 4
    cells = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert len(cells) >= 3
    monkeypatch.setenv("SYLVA_NOTEBOOK_OUT", str(tmp_path))
    namespace = {"__name__": "__notebook__"}
    for i, cell in enumerate(cells):
        exec(compile("".join(cell["source"]), "mission.ipynb cell {}".format(i), "exec"), namespace)
    assert (tmp_path / "notebook_mission.png").stat().st_size > 10000
    assert (tmp_path / "mission_log.jsonl").exists()
    assert namespace["summary"]["trees_selected"] == 1


@pytest.mark.parametrize("script", ["mission_demo.py"])
def test_mission_example_help(script):
    # The mission example itself runs a mission like the notebook; here its interface.
    p = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "python", script), "--help"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "--trees" in p.stdout
