"""A regional stand inventory tiled on Dask equals the stand detection of the whole region in
one process: the same trees, none doubled, none lost at a tile border.

Simulated: a 24 x 24 m stand scanned from nine terrestrial stations, delivered as four LAS
files with projected coordinates and their own offsets, detected with 8 m detector tiles in
region tiles of 8 m and 16 m whose borders cut through stems. Real: a mobile scan of a plot
(spanner_mls_sparse, its labelled stems) delivered as four files, 4 m detector tiles in
region tiles of 4 m and 8 m. The reference is
StandDetector.detect of the merged cloud with the detector grid anchored where the job
anchors it (the region's origin); the regional job cuts that grid into blocks, detects each
block on a worker and resolves the border candidates once (docs/region.md). The four
adjacent airborne tiles of a real survey (lasr_bcts_1..4.laz) hold no detectable stem: the
``sylva detect`` command on them says so, before the tiles run and after."""
import csv
import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import region_setup  # noqa: E402

from sylva import io as sio  # noqa: E402
from sylva import perception, region  # noqa: E402
from sylva.region.detect_job import choose_stand_config, job_dir  # noqa: E402

# Not on whole metres: the region's origin (and the anchor) is then not the points' corner.
OFFSET = [512000.37, 6200000.61, 300.0]
SIZE = 24.0
REAL = os.environ.get("SYLVA_REAL_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                                                          "real"))
MLS_OFFSET = [700000.37, 5400000.61, 0.0]
REAL_PATHS = sorted(glob.glob(os.path.join(REAL, "laz", "lasr_bcts_*.laz")))


@pytest.fixture(scope="module")
def client():
    with region_setup.local_client(2) as c:
        yield c


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    return dict(region_setup.station_survey(tmp_path_factory.mktemp("region_detect"), SIZE, OFFSET, 0.001),
                single_process={})


def single_process(paths, cfg):
    """The whole region's stand detection in one process, on the grid the job lays."""
    index = region.index_region(paths)
    ref = perception.StandDetectorConfig.from_yaml(cfg.to_yaml())
    ref.tile_anchor_xy_m = [float(index.origin[0]), float(index.origin[1])]
    result = perception.StandDetector(ref).detect(region_setup.merged_cloud(paths, index.origin))
    return [t.to_dict() for t in result.trees], result


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def assert_same_inventory(summary, output, want, want_result):
    """The job's inventory is the single-process one: the blocks' candidates (stored at full
    precision) resolve to the single-process trees bit for bit, every field, in order, and
    the CSV written is the CSV of the single-process result."""
    candidates = []
    for path in sorted(glob.glob(os.path.join(job_dir(output), "tiles", "trees_*.json"))):
        with open(path) as f:
            candidates += [perception.StandTileCandidate.from_dict(d) for d in json.load(f)]
    assert len(candidates) == summary["candidates"]
    merge = perception.StandDetectorConfig.from_yaml(summary["config"]).detector.merge_distance_m
    got = [t.to_dict() for t in perception.resolve_stand_borders(candidates, merge)]
    assert json.dumps(got) == json.dumps(want)  # NaN (no DBH) compares equal as text
    got_csv = read_csv(output)
    ref_csv = output + ".single.csv"
    want_result.write_csv(ref_csv)
    assert got_csv == read_csv(ref_csv)
    assert summary["trees"] == len(want) == len(got_csv)
    assert os.path.exists(os.path.splitext(output)[0] + ".geojson")


def tiled_equals_single(survey, client, cfg, tile_size_m, name):
    """Runs the job with region tiles of tile_size_m, checks its inventory against the
    single-process one (computed once per survey and configuration); returns (summary,
    output, the single-process trees as dicts and as the result)."""
    key = cfg.to_yaml()
    if key not in survey["single_process"]:
        survey["single_process"][key] = single_process(survey["paths"], cfg)
    want, want_result = survey["single_process"][key]
    output = str(survey["dir"] / "{}_{:g}.csv".format(name, tile_size_m))
    summary = region.detect_tiles(survey["paths"], output, client=client, config=cfg, tile_size_m=tile_size_m,
                                  quiet=True)
    assert summary["tiles"]["total"] >= 2
    assert_same_inventory(summary, output, want, want_result)
    return summary, output, want, want_result


def assert_cut_stems_counted_once(survey, output, tile_m, origin_xy, columns, radius_m, at_least):
    """Stems that region tile borders cut through (the border within their radius) are in
    the inventory once each (a detection within radius_m, on the CSV's `columns`)."""
    rel = survey["trees_xy"] - np.asarray(origin_xy)
    dist = np.abs(rel - np.round(rel / tile_m) * tile_m).min(axis=1)
    cut = np.flatnonzero(dist < 0.5 * survey["dbh"])
    assert len(cut) >= at_least, "the region tile borders must cut through stems"
    pos = np.array([[float(r[columns[0]]), float(r[columns[1]])] for r in read_csv(output)])
    found = [int((np.linalg.norm(pos - survey["trees_xy"][i], axis=1) < radius_m).sum()) for i in cut]
    assert max(found) == 1 and found.count(1) >= at_least, found


@pytest.mark.parametrize("tile_size_m", [8.0, 16.0])
def test_tiled_inventory_equals_single_process_on_a_simulated_region(survey, client, tile_size_m):
    index = region.index_region(survey["paths"])
    cfg, _, _, _ = choose_stand_config(index)
    cfg.tile_size_m = 8.0
    summary, output, want, want_result = tiled_equals_single(survey, client, cfg, tile_size_m, "trees")
    # The simulator's stem positions are at the ground, as the CSV's x, y.
    assert_cut_stems_counted_once(survey, output, tile_size_m, index.origin[:2], ("x", "y"), 0.3, 2)
    assert len(want) >= 0.6 * len(survey["dbh"]), "a real inventory, not an empty one"
    if tile_size_m == 8.0:
        # Where the detector's grid starts matters: on a grid shifted off the job's the
        # single-process inventory is another one.
        free = perception.StandDetectorConfig.from_yaml(cfg.to_yaml())
        free.tile_anchor_xy_m = [float(index.origin[0]) + 3.0, float(index.origin[1]) + 5.0]
        other = perception.StandDetector(free).detect(region_setup.merged_cloud(survey["paths"], index.origin))
        assert [t.to_dict() for t in other.trees] != want

    # A rerun finds every tile in the manifest and writes the same inventory.
    again = region.detect_tiles(survey["paths"], output, client=client, config=cfg, tile_size_m=tile_size_m,
                                quiet=True)
    assert again["tiles"]["processed_this_run"] == 0
    assert_same_inventory(again, output, want, want_result)


def test_a_tile_size_that_is_not_whole_detector_tiles_is_refused(survey):
    index = region.index_region(survey["paths"])
    cfg, _, _, _ = choose_stand_config(index)
    cfg.tile_size_m = 8.0
    with pytest.raises(ValueError, match="whole number of the stand detector's 8 m tiles"):
        region.detect_tiles(survey["paths"], str(survey["dir"] / "bad.csv"), config=cfg, tile_size_m=12.0)


@pytest.fixture(scope="module")
def mls_survey(tmp_path_factory):
    """The real mobile scan of a 12.5 x 12.4 m plot, delivered as four LAS files of 6.5 m with
    projected coordinates and their own offsets (the points are the scan's, unchanged but for
    the shift)."""
    src = os.path.join(REAL, "spanner_mls_sparse.las")
    if not os.path.exists(src):
        pytest.skip("{} is not there".format(src))
    c = sio.read_point_cloud(src, read_attributes=False)
    xyz = np.asarray(c.xyz) + np.asarray(c.origin)
    d = tmp_path_factory.mktemp("region_detect_mls")
    paths = region_setup.write_tiles(xyz, str(d / "las"), 6.5, MLS_OFFSET, 0.001)
    with open(os.path.join(REAL, "reference", "spanner_mls_sparse_stems.csv")) as f:
        stems = [r for r in csv.DictReader(f) if r["confidence"] != "doubtful"]
    return {"dir": d, "paths": paths, "single_process": {}, "trees_xy": np.array([[float(r["x"]), float(r["y"])] for r in stems]) +
            MLS_OFFSET[:2], "dbh": np.array([float(r["dbh_m"]) for r in stems])}


@pytest.mark.parametrize("tile_size_m", [4.0, 8.0])
def test_tiled_inventory_equals_single_process_on_a_real_mobile_scan(mls_survey, client, tile_size_m):
    index = region.index_region(mls_survey["paths"])
    assert len(mls_survey["paths"]) == 4
    cfg, setup, _, _ = choose_stand_config(index)
    assert setup["sensor"] == "ground", setup["choices"]
    cfg.tile_size_m = 4.0  # detector tiles of 4 m: borders through the plot's stems
    _, output, want, _ = tiled_equals_single(mls_survey, client, cfg, tile_size_m, "trees")
    assert len(want) >= 20, "a real inventory, not an empty one"
    # The labelled stems are centres at 1.3 m, matched within 0.5 m as the labels say.
    assert_cut_stems_counted_once(mls_survey, output, tile_size_m, index.origin[:2],
                                  ("breast_height_x", "breast_height_y"), 0.5, 1)


@pytest.mark.skipif(len(REAL_PATHS) != 4, reason="the real survey tiles lasr_bcts_1..4.laz are not in {}".format(REAL))
def test_an_airborne_inventory_finds_no_stems_and_says_why_before_and_after(tmp_path):
    """Airborne returns (15 per m^2) hardly sample trunks: the stand detector finds no stem
    in the four real airborne files (lasr_bcts_1..4.laz, four offsets), so an equality with
    the single-process inventory would compare two empty lists (the seams are checked on the
    surveys above, which have trees). The command says so before the tiles run and after,
    with what to do. Through ``sylva detect`` with its own LocalCluster of 2 workers, the
    parameters chosen from the data."""
    index = region.index_region(REAL_PATHS)
    assert len({tuple(np.floor(f.min)) for f in index.files}) == 4  # four offsets
    output = str(tmp_path / "cli" / "trees.csv")
    proc = subprocess.run([sys.executable, "-m", "sylva", "detect", *REAL_PATHS, "-o", output, "--tile-size", "200",
                           "--workers", "2"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert "dashboard" in proc.stderr and "tiles [" in proc.stderr
    before, after = proc.stderr.split("tiles [", 1)
    assert "airborne scan rarely samples the trunks" in before and "ground-based (mls/tls)" in before, before
    assert "airborne scan rarely samples trunks" in after, after  # the library's diagnosis of the result
    with open(os.path.splitext(output)[0] + "_summary.json") as f:
        summary = json.load(f)
    assert summary["tiles"]["total"] == 5 and summary["setup"]["sensor"] == "als"
    assert summary["trees"] == 0 and summary["candidates"] == 0
    assert "airborne" in summary["warnings"][0]["warning"]
    assert len(read_csv(output)) == 0
    assert os.path.exists(os.path.join(job_dir(output), "manifest.json"))
