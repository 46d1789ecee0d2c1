"""The stand detection of a cloud file has one request (sylva.detection_job): ``sylva detect
FILE``, ``sylva demo --cloud FILE`` (demo_mission.profile_and_detect_file_trees) and the
console (a map folder opened with --cloud FILE) make the same call with the same request and
get the same trees, on a real scan (data sylva did not make)."""
import csv
import json
import os

import numpy as np
import pytest

from sylva import perception, planning
from sylva import demo_mission as dm
from sylva.cli import main
from sylva.console.stand import Stand

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")


def _request_fields(request):
    return {"sensor": request.setup.sensor, "config_yaml": request.config_yaml,
            "config_source": request.config_source, "single_pass_max_points": request.single_pass_max_points,
            "picture_max_points": request.picture_max_points}


def record_calls(monkeypatch, module, name, fields):
    """Every call of the library function `module.name`, recorded on its way through (the real
    function runs): a list, growing, of (absolute path, fields(request))."""
    calls = []
    library_call = getattr(module, name)

    def recorded(path, request, *rest):
        calls.append((os.path.abspath(path), fields(request)))
        return library_call(path, request, *rest)

    monkeypatch.setattr(module, name, recorded)
    return calls


def test_sylva_detect_the_demo_and_the_console_make_one_request_and_find_the_same_trees(tmp_path, monkeypatch):
    cloud = os.path.join(REAL, "laz", "treels_pine_plot.laz")
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    folder = str(tmp_path / "map")
    assert main(["map", cloud, "-o", folder, "--quiet"]) == 0
    calls = record_calls(monkeypatch, perception, "profile_and_detect_file", _request_fields)
    csv_path = tmp_path / "detect" / "trees.csv"
    assert main(["detect", cloud, "-o", str(csv_path)]) == 0
    demo_trees, _, _ = dm.profile_and_detect_file_trees(cloud)
    console = Stand(folder, cloud=cloud, progress=False)
    assert not console.trees_from_cache
    assert len(calls) == 3
    assert {c[0] for c in calls} == {os.path.abspath(cloud)}
    cli_request = calls[0][1]
    assert calls[1][1] == cli_request, "the demo's request differs from sylva detect's"
    assert calls[2][1] == cli_request, "the console's request differs from sylva detect's"
    assert cli_request["sensor"] == "auto" and cli_request["config_yaml"] == ""

    with open(csv_path) as f:
        cli_xy = np.array([[float(r["x"]), float(r["y"])] for r in csv.DictReader(f)])
    demo_xy = np.array([[t["x"], t["y"]] for t in demo_trees])
    console_xy = np.array([planning.map_to_source(console.base_grid, np.array([t["x"], t["y"]], float))[:2]
                           for t in console.trees])
    assert len(cli_xy) >= 8
    # The CSV is written with millimetres; the map-frame round trip is exact to well below.
    np.testing.assert_allclose(demo_xy, cli_xy, atol=1e-3)
    np.testing.assert_allclose(console_xy, cli_xy, atol=1e-3)


def _map_request_fields(request):
    return {"sensor": request.setup.sensor, "resolution_m": request.setup.resolution_m,
            "config_yaml": request.config_yaml, "config_source": request.config_source,
            "single_pass_max_points": request.single_pass_max_points,
            "profile": (request.profile.max_sample_points, request.profile.file_chunk_points,
                        request.profile.read_threads)}


def test_sylva_map_the_demo_and_the_stand_path_make_one_map_request_and_the_same_map(tmp_path, monkeypatch):
    # `sylva demo --cloud F` makes `sylva map F`'s request (no resolution: the cell chosen from
    # the cloud), the --stand path's map of a stand's cloud (demo_mission.map_cloud_file at the
    # mission's 0.1 m) `sylva map F --resolution 0.1`'s (mapping_job.file_map_request); each
    # pair gets the same map.
    from sylva import mapping

    cloud = os.path.join(REAL, "treels_pine_plot.las")
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    calls = record_calls(monkeypatch, mapping, "profile_and_map_file", _map_request_fields)
    assert main(["map", cloud, "-o", str(tmp_path / "map"), "--quiet"]) == 0
    assert main(["demo", "--cloud", cloud, "-o", str(tmp_path / "demo"), "--quiet"]) == 0
    assert main(["map", cloud, "-o", str(tmp_path / "map01"), "--resolution", "0.1", "--quiet"]) == 0
    stand_map = dm.map_cloud_file(cloud, 0.1).result.map
    assert len(calls) == 4 and {c[0] for c in calls} == {os.path.abspath(cloud)}
    assert calls[1][1] == calls[0][1], "sylva demo --cloud's map request differs from sylva map's"
    assert calls[3][1] == calls[2][1], "the --stand path's map request differs from sylva map --resolution 0.1's"
    loaded = {d: mapping.load_map(str(tmp_path / d / "map.sylvamap")) for d in ("map", "demo", "map01")}
    for layer in ("elevation", "traversability", "occupancy"):
        for a, b in ((loaded["demo"], loaded["map"]), (stand_map, loaded["map01"])):
            np.testing.assert_array_equal(np.asarray(a[layer]), np.asarray(b[layer]), err_msg=layer)


def test_the_demo_maps_an_airborne_file_at_the_cell_sylva_map_chooses(tmp_path):
    # sylva map chooses 1 m cells for an airborne scan; sylva demo --cloud without --resolution
    # takes that choice (it used to keep its own 0.1 m default).
    cloud = os.path.join(REAL, "lidr_topography.las")
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    assert main(["map", cloud, "-o", str(tmp_path / "map"), "--quiet"]) == 0
    assert main(["demo", "--cloud", cloud, "-o", str(tmp_path / "demo"), "--quiet"]) == 0
    chosen = json.loads((tmp_path / "map" / "summary.json").read_text())["map"]["resolution_m"]
    assert chosen == pytest.approx(1.0)
    assert json.loads((tmp_path / "demo" / "map_summary.json").read_text())["map"]["resolution_m"] == chosen
