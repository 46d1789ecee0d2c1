"""Every tutorial (docs/tutorials/*.md) runs as written: its ``sh`` and ``python`` blocks, in
the page's order, in an empty folder that holds the page's input files, with ``sylva`` the
build tree's command and ``python`` blocks run by Debian's python3 importing the build tree's
package. A block that fails, fails the page with its text and output. The real inputs come
from the shared public scans; without them the pages that need them are skipped, saying so.

Blocks marked ``sh vcan`` or ``python vcan`` need a kernel with SocketCAN and a vcan0
interface, which this machine's kernel does not have: they run, after the page's other
blocks and in one boot, inside the Debian kernel that tests/can/run_in_vcan_vm.sh boots under
qemu (the host's files read-only, a scratch folder as the working directory). When qemu, the
kernel or its CAN modules are missing, the page's test is skipped naming what is missing.

Blocks marked ``cpp FILE`` or ``cmake FILE`` are excerpts of a file of the repository (the
examples that the C++ page builds and runs): each must be that file's text, verbatim. The
C++ page's commands install the SDK and build examples/cpp into SYLVA_PREFIX and
SYLVA_EXAMPLES_BUILD: CTest points them at the install and the example build of the test
install.find_package_example (a fixture of this test), so the SDK is installed and the
examples compiled once per run; without them, fresh folders of the page's own."""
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
    "drive_over_can.md": {},
    "embed_in_cpp.md": {},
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
    "drive_over_can.md": ["drive.log", "machine_status.csv"],
    "embed_in_cpp.md": ["install.log", "mission.txt"],
}
EXCERPT = re.compile(r"^```(?:cpp|cmake) (\S+)\n(.*?)^```$", re.S | re.M)
BLOCK = re.compile(r"^```(sh|python)( vcan)?\n(.*?)^```$", re.S | re.M)
VCAN_VM = ROOT / "tests" / "can" / "run_in_vcan_vm.sh"
# Booting the guest takes 6-15 s, importing sylva in it 20-40 s (software emulation).
VCAN_TIMEOUT_S = 600


def blocks(page):
    """(kind, code) of the blocks run on this machine."""
    return [(kind, code) for kind, vcan, code in all_blocks(page) if not vcan]


def all_blocks(page):
    """(kind, runs in the vcan guest, code) of every block, in the page's order."""
    return [(m.group(1), bool(m.group(2)), m.group(3)) for m in BLOCK.finditer(page.read_text(encoding="utf-8"))]


def run_vcan_blocks(page, code_blocks, folder, env):
    """Runs the page's vcan blocks in order in one boot of the qemu guest; skips naming what
    is missing when the guest cannot boot."""
    guest = folder / ".vcan"
    guest.mkdir()
    lines = ["set -u", "export PYTHONPATH={} PATH={} MPLBACKEND=Agg".format(env["PYTHONPATH"], env["PATH"]),
             'cd "$TMPDIR"']
    for i, (kind, code) in enumerate(code_blocks):
        name = guest / "block{}.{}".format(i + 1, "sh" if kind == "sh" else "py")
        name.write_text(code)
        run = "bash -euo pipefail {}".format(name) if kind == "sh" else "{} {}".format(sys.executable, name)
        lines += ["echo '=== vcan block {} ({})'".format(i + 1, kind), run,
                  'rc=$?; if [ $rc -ne 0 ]; then echo "=== vcan block {} failed ($rc)"; exit $rc; fi'.format(i + 1)]
    (guest / "guest.sh").write_text("\n".join(lines) + "\n")
    p = subprocess.run([str(VCAN_VM), "--timeout", str(VCAN_TIMEOUT_S), "--", "/bin/bash", str(guest / "guest.sh")],
                       capture_output=True, text=True, timeout=VCAN_TIMEOUT_S + 60)
    if p.returncode == 77:
        pytest.skip("{}: the vcan blocks need SocketCAN with vcan0, and this machine cannot boot the qemu guest "
                    "that has them: {}".format(page.name, p.stderr.strip().splitlines()[-1]))
    assert p.returncode == 0, "{}: the vcan blocks failed in the qemu guest ({}):\n--- output\n{}\n--- stderr\n{}".format(
        page.name, p.returncode, p.stdout[-6000:], p.stderr[-3000:])


def test_every_page_has_code_and_its_inputs():
    assert PAGES
    for page in PAGES:
        assert blocks(page), "{}: no sh or python block to run".format(page.name)
        assert page.name in INPUTS and page.name in OUTPUTS, \
            "{}: name its input and output files in INPUTS and OUTPUTS".format(page.name)


def test_excerpts_are_the_files_text():
    excerpts = [(page, m.group(1), m.group(2)) for page in PAGES
                for m in EXCERPT.finditer(page.read_text(encoding="utf-8"))]
    assert excerpts
    for page, path, text in excerpts:
        source = ROOT / path
        assert source.is_file(), "{}: the excerpt names {}, which does not exist".format(page.name, path)
        assert text in source.read_text(encoding="utf-8"), \
            "{}: this excerpt is not the text of {}:\n{}".format(page.name, path, text)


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
               MPLBACKEND="Agg", SYLVA_SOURCE_DIR=str(ROOT), SYLVA_BUILD_DIR=str(BUILD),
               SYLVA_PREFIX=os.environ.get("SYLVA_INSTALL_PREFIX") or str(tmp_path / "sylva-sdk"),
               SYLVA_EXAMPLES_BUILD=os.environ.get("SYLVA_EXAMPLES_BUILD") or str(tmp_path / "examples-build"))
    every = all_blocks(page)
    first_vcan = next((i for i, b in enumerate(every) if b[1]), len(every))
    assert all(b[1] for b in every[first_vcan:]), "{}: the vcan blocks must come after the others".format(page.name)
    for i, (kind, code) in enumerate(blocks(page)):
        cmd = ["bash", "-euo", "pipefail", "-c", code] if kind == "sh" else [sys.executable, "-c", code]
        p = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, "{} block {} ({}) failed ({}):\n{}\n--- stdout\n{}\n--- stderr\n{}".format(
            page.name, i + 1, kind, p.returncode, code, p.stdout[-3000:], p.stderr[-3000:])
    if first_vcan < len(every):
        run_vcan_blocks(page, [(kind, code) for kind, _, code in every[first_vcan:]], tmp_path, env)
    absent = [f for f in OUTPUTS[page.name] if not (tmp_path / f).is_file() or (tmp_path / f).stat().st_size == 0]
    assert not absent, "{}: the page's code did not write {}".format(page.name, absent)
