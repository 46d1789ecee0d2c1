"""The Python SDK as a user installs it, following the README: a fresh
``python3 -m venv --system-site-packages`` made from Debian's python3, then
``pip install --no-build-isolation .`` in the source tree. Everything after that runs the
installed package only: nothing imports sylva from the build tree (PYTHONPATH is cleared).

- every file of python/sylva is installed (packages and their data found automatically);
- ``sylva --version`` imports the installed extension;
- ``sylva demo`` in its reduced CI form (tests/scenarios/test_mission_demo.py) grabs its trees;
- ``sylva map`` maps a real scan (skipped, saying so, when the shared data are absent);
- the example notebook runs cell by cell in a real Jupyter kernel (nbclient + ipykernel)
  whose kernelspec points at the venv's python.

Run by CTest (label ``install``); the pip build is cheap after ``make build`` because it is
mostly ccache hits (setup.py).
"""
import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(os.environ.get("SYLVA_SOURCE_DIR") or pathlib.Path(__file__).resolve().parents[2])
REAL_DATA = pathlib.Path(os.environ.get("SYLVA_REAL_DATA_DIR") or ROOT.parent / "shared" / "data" / "real")
# The installed package, never the build tree's.
ENV = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
ENV.update(PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1", MPLBACKEND="Agg")


def _run(cmd, timeout, cwd=None, env=None):
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env or ENV, capture_output=True, text=True,
                       timeout=timeout)
    assert p.returncode == 0, "{} failed ({}):\n{}\n{}".format(" ".join(map(str, cmd)), p.returncode,
                                                               p.stdout[-3000:], p.stderr[-5000:])
    return p


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """The README's two commands (`make install-venv`), with the venv outside the source tree."""
    path = tmp_path_factory.mktemp("sylva_install") / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", path], timeout=300)
    _run([path / "bin" / "pip", "install", "--no-build-isolation", "."], cwd=ROOT, timeout=3000)
    return path


def _site_packages(venv):
    p = _run([venv / "bin" / "python", "-c", "import sylva, os; print(os.path.dirname(sylva.__file__))"],
             timeout=60, cwd=venv)
    return pathlib.Path(p.stdout.strip())


def test_installed_package_has_every_source_file(venv):
    installed = _site_packages(venv)
    assert installed.is_relative_to(venv), installed
    source = ROOT / "python" / "sylva"
    wanted = sorted(f.relative_to(source) for f in source.rglob("*")
                    if f.is_file() and "__pycache__" not in f.parts and f.suffix != ".pyc")
    assert wanted, source
    missing = [str(f) for f in wanted if not (installed / f).is_file()]
    assert not missing, "not installed: {}".format(missing)
    assert list(installed.glob("_sylva*.so")), "the extension is missing"


def test_version_imports_the_installed_extension(venv):
    p = _run([venv / "bin" / "sylva", "--version"], timeout=60, cwd=venv)
    version = _run([sys.executable, "-c", "import tomllib; print(tomllib.load(open('pyproject.toml', 'rb'))"
                    "['project']['version'])"], timeout=60, cwd=ROOT).stdout.strip()
    assert p.stdout.strip() == "sylva " + version
    p = _run([venv / "bin" / "python", "-c", "import sylva._sylva as e; print(e.__file__)"], timeout=60, cwd=venv)
    assert pathlib.Path(p.stdout.strip()).is_relative_to(venv), p.stdout


def test_reduced_demo_grabs_its_trees(venv, tmp_path):
    out = tmp_path / "demo"
    # The reduced form of the main job that the scenario test runs from the build tree.
    _run([venv / "bin" / "sylva", "demo", "-o", out, "--trees", "2", "--size", "30", "--resolution", "0.2",
          "--clutter", "low", "--seed", "3", "--quiet"], timeout=1200, cwd=tmp_path)
    s = json.loads((out / "summary.json").read_text())
    assert s["mission_status"] == "finished", s
    assert s["trees_selected"] == 2
    assert s["trees_grabbed"] == 2, s["trees"]
    assert (out / "report.html").stat().st_size > 1000


def test_map_of_a_real_scan(venv, tmp_path):
    cloud = REAL_DATA / "treels_pine_plot.las"
    if not cloud.is_file():
        pytest.skip("real data absent: {} (the shared public scans, see its README)".format(cloud))
    out = tmp_path / "map"
    _run([venv / "bin" / "sylva", "map", cloud, "-o", out, "--resolution", "0.2", "--quiet"], timeout=600,
         cwd=tmp_path)
    s = json.loads((out / "summary.json").read_text())
    # A 10 x 10 m terrestrial scan of a pine plot: a 50 x 50 cell map, most cells with a
    # ground elevation, the stems (about 13 at breast height) obstacles, most ground free.
    cells = s["map"]["cells_x"] * s["map"]["cells_y"]
    assert 45 <= s["map"]["cells_x"] <= 60 and 45 <= s["map"]["cells_y"] <= 60, s["map"]
    assert s["cells"]["with_elevation"] > 0.8 * cells, s["cells"]
    assert 13 <= s["cells"]["obstacle"] < 0.5 * cells and s["cells"]["free"] > 0.5 * cells, s["cells"]
    for f in ("elevation.tif", "traversability.tif", "occupancy.tif"):
        assert (out / f).read_bytes()[:4] == b"II*\x00", f  # little-endian TIFF
    assert (out / "map.sylvamap").stat().st_size > 10000


def test_example_notebook_in_a_jupyter_kernel(venv, tmp_path):
    import nbclient  # Debian python3-nbclient (scripts/debian-packages.txt), with nbformat
    import nbformat
    # A kernelspec of the venv's interpreter (ipykernel comes from the system site packages).
    spec = tmp_path / "jupyter" / "kernels" / "sylva-venv"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [str(venv / "bin" / "python"), "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "sylva (venv)", "language": "python"}))
    nb = nbformat.read(str(ROOT / "examples" / "notebooks" / "mission.ipynb"), as_version=4)
    n_code = sum(c.cell_type == "code" for c in nb.cells)
    # One cell of the test's own at the end: where the kernel imported sylva from.
    nb.cells.append(nbformat.v4.new_code_cell("import sylva, sylva._sylva\nprint(sylva._sylva.__file__)"))
    out = tmp_path / "out"
    out.mkdir()
    saved = dict(os.environ)
    try:
        os.environ.clear()
        os.environ.update(ENV, JUPYTER_PATH=str(tmp_path / "jupyter"), SYLVA_NOTEBOOK_OUT=str(out))
        client = nbclient.NotebookClient(nb, kernel_name="sylva-venv", timeout=900,
                                         resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
    finally:
        os.environ.clear()
        os.environ.update(saved)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) == n_code + 1
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    where = "".join(o.get("text", "") for o in code[-1].outputs if o.output_type == "stream").strip()
    assert pathlib.Path(where).is_relative_to(venv), where
    assert (out / "notebook_mission.png").stat().st_size > 10000
    assert (out / "mission_log.jsonl").stat().st_size > 0
