"""The three-source evaluation's scoring (sylva.evaluation.scoring) on hand-made maps and
detections, so that each definition is checked apart from the pipeline it scores: stem
matching with doubtful stems, trunk obstacles, ground against a terrain function and against
reference points, open ground, pooling; and the real plots' transforms keep their labels."""
import numpy as np
import pytest

from sylva import mapping
from sylva.evaluation import cases, scoring, three_sources


def _grid(nx=60, ny=50, res=0.1, origin=(1000.0, 2000.0, 300.0)):
    g = mapping.GridMap([0.0, 0.0], res, nx, ny)
    g.geo_origin = list(origin)
    g.add("elevation", 0.0)
    g.add("occupancy", 0.0)
    return g


def _stems(xy, dbh, scored=None):
    xy = np.asarray(xy, float).reshape(-1, 2)
    return {"x": xy[:, 0], "y": xy[:, 1], "dbh_m": np.asarray(dbh, float),
            "scored": np.ones(len(xy), bool) if scored is None else np.asarray(scored, bool)}


def test_detection_matching_counts_doubtful_stems_neither_way():
    stems = _stems([[0, 0], [2, 0], [4, 0], [6, 0]], [0.3, 0.2, 0.25, 0.1], scored=[True, True, True, False])
    det = {"x": np.array([0.1, 2.6, 6.05, 9.0]), "y": np.array([0.0, 0.0, 0.0, 0.0]),
           "dbh_m": np.array([0.32, 0.2, 0.1, np.nan])}
    s = scoring.score_detection(det, stems)
    # (0,0) matched; (2,0) is 0.6 m away: a miss and a false positive; (6,0) doubtful: neither.
    assert (s["true_positives"], s["false_negatives"], s["false_positives"], s["matched_doubtful"]) == (1, 2, 2, 1)
    assert s["recall"] == pytest.approx(1 / 3) and s["precision"] == pytest.approx(1 / 3)
    assert s["dbh_rmse_m"] == pytest.approx(0.02)
    # One detection per stem: a second detection beside a matched stem is a false positive.
    det2 = {"x": np.array([0.0, 0.1]), "y": np.array([0.0, 0.0]), "dbh_m": np.array([0.3, 0.3])}
    s2 = scoring.score_detection(det2, _stems([[0, 0]], [0.3]))
    assert (s2["true_positives"], s2["false_positives"]) == (1, 1)
    # The scored area leaves out stems and detections outside it.
    s3 = scoring.score_detection(det, stems, area=(-1, -1, 3, 1))
    assert (s3["true_stems"], s3["detections"]) == (2, 2)


def test_a_trunk_is_an_obstacle_with_half_its_cells_and_its_centre_occupied():
    g = _grid()
    occ = np.asarray(g["occupancy"])
    xs, ys = scoring.cell_centres(g)
    cx, cy = 1002.0, 2002.0
    stems = _stems([[cx, cy]], [0.42])
    gx, gy = np.meshgrid(xs, ys)
    inside = (gx - cx) ** 2 + (gy - cy) ** 2 <= 0.21 ** 2
    n = int(inside.sum())
    assert n >= 12
    cells = np.argwhere(inside)
    ci = scoring.cell_of(g, np.array([cx]), np.array([cy]))
    centre = (ci[1][0], ci[0][0])
    assert scoring.score_trunks(g, stems)["trunk_obstacle_fraction"] == 0.0
    # Half of the cells but not the centre: not an obstacle.
    others = [tuple(c) for c in cells if tuple(c) != centre]
    for j, i in others[:(n + 1) // 2]:
        occ[j, i] = 1.0
    assert scoring.score_trunks(g, stems)["trunk_obstacle_fraction"] == 0.0
    occ[centre] = 1.0
    r = scoring.score_trunks(g, stems)
    assert r["trunk_obstacle_fraction"] == 1.0 and r["trunks_checked"] == 1
    # Thin stems and doubtful stems are not checked.
    assert scoring.score_trunks(g, _stems([[cx, cy]], [0.15]))["trunks_checked"] == 0
    assert scoring.score_trunks(g, _stems([[cx, cy]], [0.4], [False]))["trunks_checked"] == 0


class _Truth(cases.CaseTruth):
    def __init__(self, plane, ground_xyz, veg_xyz):
        super().__init__()
        self.terrain = plane
        self.extent = (1000.0, 2000.0, 1006.0, 2005.0)
        self.points_xyz = np.vstack([ground_xyz, veg_xyz])
        self.points_ground = np.r_[np.ones(len(ground_xyz), bool), np.zeros(len(veg_xyz), bool)]
        self.points_vegetation = ~self.points_ground


def test_ground_against_a_terrain_function_inliers_outliers_open_ground():
    g = _grid()
    xs, ys = scoring.cell_centres(g)
    gx, gy = np.meshgrid(xs, ys)

    def plane(x, y):
        return 300.0 + 0.2 * (np.asarray(x) - 1000.0)

    elev = np.asarray(g["elevation"])
    elev[:] = plane(gx, gy) - 300.0 + 0.02          # 2 cm above the truth everywhere
    elev[30, 5] += 0.5                                # one outlier cell
    elev[20, 20] = np.nan                             # one unknown cell
    ground = np.column_stack([gx.ravel(), gy.ravel(), plane(gx, gy).ravel()])
    veg = np.array([[1003.0, 2003.0, plane(1003.0, 2003.0) + 1.0]])   # a low branch over one cell
    t = _Truth(plane, ground, veg)
    t.solid_discs = np.array([[1001.0, 2001.0, 0.15]])
    occ = np.asarray(g["occupancy"])
    occ[40, 50] = 1.0                                  # an obstacle on open ground
    r = scoring.score_ground_function(g, t)
    assert r["ground_inlier_rmse_m"] == pytest.approx(0.02, abs=1e-5)
    assert r["ground_outlier_fraction"] == pytest.approx(1.0 / r["ground_cells_scored"])
    assert r["ground_cells"] - r["ground_cells_scored"] == 1
    assert r["true_slope_max"] == pytest.approx(0.2, abs=1e-6)
    # Cells of the disc and its neighbours are no ground cells; open ground keeps 0.6 m from it
    # and leaves out the branch's cell and its neighbours.
    assert r["ground_cells"] < 60 * 50 - 9
    assert r["open_ground_cells"] < r["ground_cells"] - 9 * 9
    assert r["open_ground_free_fraction"] == pytest.approx(1.0 - 1.0 / r["open_ground_cells"])


def test_ground_against_reference_points_and_coverage():
    g = _grid(origin=(0.0, 0.0, 0.0))
    elev = np.asarray(g["elevation"])
    elev[:, :30] = np.nan                              # the left half unknown
    xs, ys = scoring.cell_centres(g)
    gx, gy = np.meshgrid(xs, ys)
    ref = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.1)])
    r = scoring.score_ground_points(g, ref)
    assert r["reference_points_covered_fraction"] == pytest.approx(0.5)
    assert r["ground_rmse_m"] == pytest.approx(0.1)
    pooled = scoring.pool_map([r, r])
    assert pooled["reference_points_covered_fraction"] == pytest.approx(0.5)
    assert pooled["ground_rmse_m"] == pytest.approx(0.1)


def test_checks_and_pools_judge_against_the_targets():
    rec = {"pool": "als", "status": "ok", "name": "a", "figures": {
        "reference_points": 100, "reference_points_covered": 95, "ground_cells_scored": 10, "ground_inlier_cells": 10,
        "ground_rmse_m": 0.2, "ground_inlier_rmse_m": 0.2}}
    bad = {"pool": "als", "status": "unavailable", "name": "b", "reason": "LAZ"}
    pooled = three_sources.pool_records([rec, bad], mapping=True, detection=False)["als"]
    assert all(c["pass"] for c in pooled["checks"]) and not pooled["pass"] and pooled["unavailable"] == ["b"]
    assert three_sources.checks({"recall": 0.92}, three_sources.TARGETS["standgen"], {"recall"})[0]["pass"] is False


def test_the_slope_transform_and_the_ground_model_keep_the_stems_vertical():
    xyz = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 3.0], [10.0, 0.0, 1.0]])
    dz = cases.plane_shear(xyz, 0.3, 0.0)
    assert dz[0] == dz[1] and dz[2] - dz[0] == pytest.approx(3.0)
    rng = np.random.default_rng(0)
    g = rng.uniform(0, 10, (5000, 2))
    ground = np.column_stack([g, 0.2 * g[:, 0] + 0.1 * np.sin(g[:, 1])])
    f = cases.ground_model_from_points(ground, 0.5, use_lowest=False)
    assert np.max(np.abs(f(g[:, 0], g[:, 1]) - ground[:, 2])) < 0.08


def test_the_snag_mark_is_scored_against_the_truths_snags(tmp_path):
    # Four scored stems, the last a snag, one doubtful snag; detections marked snags on the
    # second live stem, the true snag and the doubtful one (which counts neither way).
    stems = dict(_stems([[0, 0], [2, 0], [4, 0], [6, 0], [8, 0]], [0.3, 0.2, 0.25, 0.2, 0.2],
                        scored=[True, True, True, True, False]), snag=np.array([False, False, False, True, True]))
    det = {"x": np.array([0.0, 2.0, 4.0, 6.0, 8.0]), "y": np.zeros(5), "dbh_m": np.full(5, 0.2),
           "snag": np.array([False, True, False, True, True])}
    s = scoring.score_detection(det, stems)
    assert (s["live_trees_matched"], s["live_trees_marked_snag"]) == (3, 1)
    assert s["live_marked_snag_fraction"] == pytest.approx(1 / 3)
    assert (s["snags_true"], s["snags_matched"], s["snags_marked"], s["snags_marked_fraction"]) == (1, 1, 1, 1.0)
    # Pooled: the counts add, the shares are of the sums.
    s2 = scoring.score_detection(dict(det, snag=np.zeros(5, bool)), stems)
    p = scoring.pool_detection([s, s2])
    assert (p["live_trees_matched"], p["live_trees_marked_snag"], p["snags_marked"]) == (6, 1, 1)
    assert p["live_marked_snag_fraction"] == pytest.approx(1 / 6) and p["snags_marked_fraction"] == 0.5
    # The full form judges the stand model's pools also on a floor of snags marked, over the
    # pooled snags only (s2 marks none, s its one): not per case, not in the quick form.
    from sylva.evaluation import three_sources
    rec = lambda f: {"name": "c", "pool": "standgen", "status": "ok", "figures": dict(f, true_stems=5)}  # noqa: E731
    for figures, full_form, judged, passed in (([s2], True, True, False), ([s, s2], True, True, True),
                                               ([s2], False, False, None)):
        ch = {c["metric"]: c for c in three_sources.pool_records([rec(f) for f in figures], mapping=False,
                                                                 full_form=full_form)["standgen"]["checks"]}
        assert ("snags_marked_fraction" in ch) is judged
        if judged:
            assert ch["snags_marked_fraction"]["pass"] is passed and ch["snags_marked_fraction"]["target"] == ">= 0.2"
    # Either side silent about snags: no snag figures, and no pooled ones.
    assert "live_trees_matched" not in scoring.score_detection({k: det[k] for k in ("x", "y", "dbh_m")}, stems)
    assert "live_marked_snag_fraction" not in scoring.pool_detection(
        [s, scoring.score_detection(det, _stems([[0, 0]], [0.3]))])
    # The CSV's class column is read; any other value is an error naming the file and line.
    from sylva.evaluation import cli_runs
    path = tmp_path / "trees.csv"
    path.write_text("id,x,y,z,dbh_m,score,source,class\n1,0,0,0,0.3,1,stem,tree\n2,2,0,0,0.2,1,stem,Snag\n")
    assert cli_runs.read_detections_csv(str(path))["snag"].tolist() == [False, True]
    path.write_text("id,x,y,z,dbh_m,score,source,class\n1,0,0,0,0.3,1,stem,dead\n")
    with pytest.raises(ValueError, match="trees.csv line 2: class must be tree or snag"):
        cli_runs.read_detections_csv(str(path))
    # A labelled plot's stem is a snag when its notes call it one ("snag/broken stem");
    # a note that only mentions the word is not a label.
    ref = tmp_path / "plot_stems.csv"
    ref.write_text('id,x,y,dbh_m,coverage,points,confidence,notes\n1,0,0,0.2,1,500,certain,\n'
                   '2,1,1,0.18,1,400,probable,"leaning; snag/broken stem, top at ~2.0 m"\n'
                   '3,2,2,0.25,1,600,certain,"crown sparse, not a snag"\n')
    assert cases.read_reference_stems(str(ref))["snag"].tolist() == [False, True, False]
