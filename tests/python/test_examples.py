"""The Python examples run. The notebook runs in a Jupyter kernel against the installed
package (tests/install/test_pip_install.py)."""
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


@pytest.mark.parametrize("script", ["mission_demo.py"])
def test_mission_example_help(script):
    # The mission example itself runs a mission like the notebook; here its interface.
    p = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "python", script), "--help"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "--trees" in p.stdout
