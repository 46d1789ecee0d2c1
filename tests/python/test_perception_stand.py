"""Stand detection with parameters from the data (sylva.perception.profile_and_detect_file, the
path `sylva detect` takes): the shared real plots scored against their hand-labelled stems,
the CLI's record of what it chose, and what it says when it finds nothing."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import perception

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")
PLOTS = ("treels_pine_plot", "spanner_mls_sparse")
ALS = os.path.join(REAL, "lidr_topography.las")
have_plots = all(os.path.isfile(os.path.join(REAL, "reference", p + "_stems.csv")) for p in PLOTS)


def _labelled(name):
    with open(os.path.join(REAL, "reference", name + "_stems.csv")) as f:
        rows = list(csv.DictReader(f))
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    return xy, np.array([float(r["dbh_m"]) for r in rows]), np.array([r["confidence"] for r in rows])


def _match(det_xy, true_xy, radius=0.5):
    """Greedy nearest pairs within radius, one detection per stem."""
    if len(det_xy) == 0 or len(true_xy) == 0:
        return []
    d = np.linalg.norm(det_xy[:, None, :] - true_xy[None, :, :], axis=2)
    pairs, used_d, used_t = [], set(), set()
    for flat in np.argsort(d, axis=None):
        i, j = np.unravel_index(flat, d.shape)
        if d[i, j] > radius:
            break
        if i not in used_d and j not in used_t:
            used_d.add(i)
            used_t.add(j)
            pairs.append((int(i), int(j)))
    return pairs


@pytest.mark.skipif(not have_plots, reason="shared real data (../shared/data/real) not present")
def test_real_plots_against_their_labelled_stems():
    # Certain and probable stems count, doubtful ones neither way; 0.5 m match radius at
    # breast height; pooled over the two plots.
    tp = fp = fn = 0
    err = []
    for name in PLOTS:
        p = perception.profile_and_detect_file(os.path.join(REAL, name + ".las"))
        assert not p.warnings, p.warnings
        r = p.result
        origin = np.asarray(r.origin)
        det = np.array([np.asarray(t.breast_height_xy) + origin[:2] for t in r.trees]).reshape(-1, 2)
        dbh = np.array([t.dbh_m for t in r.trees])
        xy, tdbh, conf = _labelled(name)
        counted = conf != "doubtful"
        pairs = _match(det, xy)
        hit = sum(1 for _, j in pairs if counted[j])
        doubtful_hits = sum(1 for _, j in pairs if not counted[j])
        tp += hit
        fp += len(det) - hit - doubtful_hits
        fn += int(counted.sum()) - hit
        err += [dbh[i] - tdbh[j] for i, j in pairs if counted[j] and np.isfinite(dbh[i])]
    recall, precision = tp / (tp + fn), tp / max(1, tp + fp)
    rmse = float(np.sqrt(np.mean(np.square(err))))
    assert recall >= 0.90, (tp, fp, fn)
    assert precision >= 0.95, (tp, fp, fn)
    assert rmse <= 0.03, rmse


def test_normalised_cloud_gets_the_plane_z_0_and_the_choice_is_recorded():
    rng = np.random.default_rng(2)
    ground = np.c_[rng.uniform(0, 12, (20000, 2)), rng.normal(0, 0.01, 20000)]
    stems = []
    for x, y, r in [(3.0, 3.0, 0.15), (8.0, 4.0, 0.2), (5.0, 9.0, 0.12)]:
        h = rng.uniform(0.0, 6.0, 6000)
        a = rng.uniform(0, 2 * np.pi, 6000)
        stems.append(np.c_[x + r * np.cos(a), y + r * np.sin(a), h])
    cloud = sylva.core.PointCloud(np.vstack([ground] + stems))
    p = perception.profile_and_detect(cloud)
    assert p.profile.z_normalised
    assert p.setup.config.z_is_height_above_ground
    assert any("z = 0" in c for c in p.setup.choices), p.setup.choices
    assert len(p.result.trees) == 3
    with pytest.raises(ValueError, match="sensor"):
        perception.StandSetupRequest("radar")


@pytest.mark.skipif(not (have_plots and os.path.isfile(ALS)), reason="shared real data not present")
def test_sylva_detect_records_its_choices_and_says_why_it_found_nothing(tmp_path):
    out = tmp_path / "pine" / "trees.csv"
    proc = subprocess.run([sys.executable, "-m", "sylva", "detect", os.path.join(REAL, "treels_pine_plot.las"),
                           "-o", str(out), "--sensor", "tls"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "chosen:  sensor: tls" in proc.stderr
    summary = json.loads((tmp_path / "pine" / "trees_summary.json").read_text())
    assert summary["setup"]["sensor"] == "tls" and not summary["setup"]["sensor_from_profile"]
    assert summary["trees"] >= 14 and summary["warnings"] == []
    assert summary["profile"]["z_normalised"] is False
    # An airborne file: no trunks below the crowns; the command says so and what to do.
    proc = subprocess.run([sys.executable, "-m", "sylva", "detect", ALS, "-o", str(tmp_path / "als.csv")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "warning: found 0 trees" in proc.stderr
    assert "airborne" in proc.stderr and "--sensor mls/tls" in proc.stderr
    assert json.loads((tmp_path / "als_summary.json").read_text())["warnings"]
    proc = subprocess.run([sys.executable, "-m", "sylva", "detect", ALS, "-o", str(tmp_path / "x.csv"), "--sensor",
                           "radar"], capture_output=True, text=True)
    assert proc.returncode != 0 and "--sensor" in proc.stderr


@pytest.mark.skipif(not os.path.isfile(os.path.join(REAL, "spanner_mls_sparse.las")), reason="shared real data missing")
def test_a_laz_is_decoded_once_for_profile_picture_and_detection(tmp_path):
    # The profile's pass keeps a LAZ's points for the detection and every k-th point for the
    # picture: the same trees as when the file is read a second time, the picture exactly
    # every k-th point; sylva detect writes the same CSV.
    from sylva import io as sio

    laz = str(tmp_path / "plot.laz")
    sio.write_point_cloud(laz, sio.read_point_cloud(os.path.join(REAL, "spanner_mls_sparse.las")))
    whole = sio.read_point_cloud(laz)
    request = perception.StandDetectionRequest()
    request.picture_max_points = 100000
    once = perception.profile_and_detect_file(laz, request)
    request.single_pass_max_points = 1000  # too many points to keep: read twice
    twice = perception.profile_and_detect_file(laz, request)
    assert once.file_passes == 1 and twice.file_passes == 2
    a, b = ([t.to_dict() for t in r.result.trees] for r in (once, twice))
    assert len(a) >= 20 and a == b
    assert once.result.crs_wkt == twice.result.crs_wkt and once.result.points == twice.result.points
    xyz = np.asarray(whole.xyz) + np.asarray(whole.origin)
    step = len(xyz) // 100000
    assert step > 1
    for r in (once, twice):
        np.testing.assert_allclose(np.asarray(r.picture_xyz), xyz[::step], rtol=0, atol=1e-9)
    out = str(tmp_path / "trees.csv")
    proc = subprocess.run([sys.executable, "-m", "sylva", "detect", laz, "-o", out], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    twice.result.write_csv(str(tmp_path / "twice.csv"))
    assert open(out).read() == open(tmp_path / "twice.csv").read()
