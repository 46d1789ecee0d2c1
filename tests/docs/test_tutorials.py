"""Every tutorial (docs/tutorials/*.md) runs as written: its ``sh`` and ``python`` blocks, in
the page's order, in an empty folder that holds the page's input files, with ``sylva`` the
build tree's command and ``python`` blocks run by Debian's python3 importing the build tree's
package. A block that fails, fails the page with its text and output. The real inputs come
from the shared public scans; without them the pages that need them are skipped, saying so."""
import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(os.environ.get("SYLVA_SOURCE_DIR") or pathlib.Path(__file__).resolve().parents[2])
BUILD = pathlib.Path(os.environ.get("SYLVA_BUILD_DIR") or ROOT / "build")
REAL = pathlib.Path(os.environ.get("SYLVA_REAL_DATA_DIR") or ROOT.parent / "shared" / "data" / "real")
PAGES = sorted((ROOT / "docs" / "tutorials").glob("*.md"))

# What each page's folder holds before its first block: the names the page uses, and the
# shared files standing in for a reader's own (the page says which).
INPUTS = {
    "map_your_own_scan.md": {"scan.laz": "laz/treels_pine_plot.laz"},
    "inventory_a_stand.md": {"scan.laz": "laz/treels_pine_plot.laz",
                             "measured_stems.csv": "reference/treels_pine_plot_stems.csv"},
    "plan_approach_poses.md": {"scan.laz": "laz/treels_pine_plot.laz"},
    "script_a_mission.md": {},
}
# What the page says its code writes.
OUTPUTS = {
    "map_your_own_scan.md": ["scan_map/elevation.tif", "scan_map/map.sylvamap", "scan_map_02/summary.json",
                             "scan_map_gentle/traversability.tif", "keep_out.geojson",
                             "scan_map_corrected/occupancy.tif"],
    "inventory_a_stand.md": ["trees.csv", "trees.geojson", "trees.png", "trees_summary.json", "harvest.csv"],
    "plan_approach_poses.md": ["stand_map/map.sylvamap", "trees.csv", "plan.json", "plan.png", "approach_poses.csv",
                               "small_plot.json"],
    "script_a_mission.md": ["stand.yaml", "stand.sylvamap", "mission_log.jsonl", "outcomes.json", "trajectory.csv",
                            "report/report.html", "report/paths.png", "report/timeline.png"],
}
BLOCK = re.compile(r"^```(sh|python)\n(.*?)^```$", re.S | re.M)


def blocks(page):
    return [(m.group(1), m.group(2)) for m in BLOCK.finditer(page.read_text(encoding="utf-8"))]


def test_every_page_has_code_and_its_inputs():
    assert PAGES
    for page in PAGES:
        assert blocks(page), "{}: no sh or python block to run".format(page.name)
        assert page.name in INPUTS and page.name in OUTPUTS, \
            "{}: name its input and output files in INPUTS and OUTPUTS".format(page.name)


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_the_page_runs_as_written(page, tmp_path):
    missing = [REAL / src for src in INPUTS[page.name].values() if not (REAL / src).is_file()]
    if missing:
        pytest.skip("the shared real data are absent: {} (see its README)".format(missing[0]))
    for name, src in INPUTS[page.name].items():
        shutil.copy(REAL / src, tmp_path / name)
    bin_dir = tmp_path / ".bin"
    bin_dir.mkdir()
    (bin_dir / "sylva").write_text("#!/bin/sh\nexec {} -m sylva \"$@\"\n".format(sys.executable))
    (bin_dir / "sylva").chmod(0o755)
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"), PATH="{}:{}".format(bin_dir, os.environ["PATH"]),
               MPLBACKEND="Agg")
    for i, (kind, code) in enumerate(blocks(page)):
        cmd = ["bash", "-euo", "pipefail", "-c", code] if kind == "sh" else [sys.executable, "-c", code]
        p = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, "{} block {} ({}) failed ({}):\n{}\n--- stdout\n{}\n--- stderr\n{}".format(
            page.name, i + 1, kind, p.returncode, code, p.stdout[-3000:], p.stderr[-3000:])
    absent = [f for f in OUTPUTS[page.name] if not (tmp_path / f).is_file() or (tmp_path / f).stat().st_size == 0]
    assert not absent, "{}: the page's code did not write {}".format(page.name, absent)
