"""``sylva demo --cloud FILE`` on a real scan (data sylva did not make): its trees are the ones
``sylva detect FILE`` finds, by the same call on the file (the console's too), written to the
same CSV and GeoJSON; its summary counts them and keeps the cloud's origin."""
import json
import os

import pytest

from sylva import io
from sylva.cli import main

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")


def test_the_demo_detects_a_file_as_sylva_detect_does(tmp_path):
    cloud = os.path.join(REAL, "treels_pine_plot.las")
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    demo, detect = tmp_path / "demo", tmp_path / "detect"
    assert main(["demo", "--cloud", cloud, "-o", str(demo), "--quiet"]) == 0
    assert main(["detect", cloud, "-o", str(detect / "trees.csv")]) == 0
    for name in ("trees.csv", "trees.geojson"):
        assert (demo / name).read_bytes() == (detect / name).read_bytes(), name
    rows = (demo / "trees.csv").read_text().strip().splitlines()[1:]
    summary = json.loads((demo / "summary.json").read_text())
    detected = json.loads((detect / "trees_summary.json").read_text())
    assert summary["detections"] == len(rows) == detected["trees"] >= 8
    assert summary["detection"]["warnings"] == detected["warnings"]
    assert summary["detection"]["choices"] == detected["setup"]["choices"]
    assert summary["cloud_origin"] == pytest.approx(list(io.read_point_cloud(cloud).origin))
