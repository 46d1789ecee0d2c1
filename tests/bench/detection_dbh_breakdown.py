"""Per-stem DBH error breakdown of machine-scan patches saved by `sylva eval detection
--machine-dump DIR` (docs/detection.md, "Stem fit", elliptic sections).

For every matched stem >= 0.15 m seen on at least half its circumference (the DBH
condition of the detection targets, scored as in sylva.evaluation.detection) it prints the DBH error next to the
first-order error of a circle fitted to the visible half of the simulated elliptic stem,
-1.43 e D cos 2(phi - theta) (phi: major axis, theta: direction from the stem to the machine),
the detector's ground error at the stem base and the breast-height circle's fit figures.

    PYTHONPATH=build-perc/python python3 tests/bench/detection_dbh_breakdown.py DIR [--config YAML]
"""
import argparse
import glob
import os

import numpy as np

from sylva import perception
from sylva.evaluation.detection import match, stem_visibility


def stems(dump_dir, config):
    rows = []
    for path in sorted(glob.glob(os.path.join(dump_dir, "*.npz"))):
        z = np.load(path)
        e = z["expected_in_local"]
        c = perception.TreeDetectorConfig.from_yaml(config.to_yaml())
        c.crop_box_xy_m = [e[0] - 3.0, e[1] - 3.0, e[0] + 3.0, e[1] + 3.0]
        loc = np.asarray(z["local_xyz"])
        res = perception.TreeDetector(c).detect(loc, expected_xy=e)
        T = np.asarray(z["map_T_local"])
        xyz = loc @ T[:3, :3].T + T[:3, 3]
        truth = {"position": z["tree_position"], "dbh_m": z["tree_dbh_m"], "base_z": z["tree_base_z"],
                 "breast_height_center": z["tree_breast_height_center"]}
        expected, txy = z["expected_map"], z["tree_position"]
        tin = np.flatnonzero(np.all(np.abs(txy - expected) <= 2.7, axis=1))
        counts, cover = stem_visibility(xyz, truth, tin)
        seen, cov = tin[counts >= 30], cover[counts >= 30]
        dets = res.trees
        dpos = np.array([T[:3, :3] @ np.asarray(d.position) + T[:3, 3] for d in dets]).reshape(-1, 3)
        din = np.flatnonzero(np.all(np.abs(dpos[:, :2] - expected) <= 2.7, axis=1))
        for i, j, _ in match(dpos[din, :2], txy[seen]):
            d, tj = dets[din[i]], seen[j]
            D, ell, phi = (float(z[k][tj]) for k in ("tree_dbh_m", "tree_ellipticity", "tree_ellipse_azimuth_rad"))
            if D < 0.15 or cov[j] < 0.5 or not np.isfinite(d.dbh_m):
                continue
            v = T[:2, 3] - z["tree_breast_height_center"][tj][:2]
            theta = np.arctan2(v[1], v[0])
            rows.append({"file": os.path.basename(path), "tree": int(z["tree_id"][tj]), "D": D, "e": ell,
                         "coverage": float(cov[j]), "dbh": float(d.dbh_m), "err": float(d.dbh_m - D),
                         "circle_err": float(d.dbh_fit.diameter_m - D),
                         "ellipse_pred": float(-1.43 * ell * D * np.cos(2 * (phi - theta))),
                         "ground_err": float(dpos[din[i], 2] - z["tree_base_z"][tj]),
                         "slice_points": int(d.dbh_fit.num_points), "section_e": float(d.dbh_section.ellipticity),
                         "distance_m": float(np.linalg.norm(v))})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dump_dir")
    ap.add_argument("--config", help="TreeDetectorConfig YAML (default: the machine sweep's detector)")
    a = ap.parse_args()
    cfg = (perception.TreeDetectorConfig.from_yaml(open(a.config).read()) if a.config
           else perception.MachineSweepConfig().detector)
    rows = stems(a.dump_dir, cfg)
    if not rows:
        raise SystemExit("no matched stems >= 0.15 m with coverage >= 0.5 in " + a.dump_dir)
    rms = lambda x: 100 * float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    err = np.array([r["err"] for r in rows])
    circ = np.array([r["circle_err"] for r in rows])
    pred = np.array([r["ellipse_pred"] for r in rows])
    print("stems {}: DBH RMSE {:.2f} cm (bias {:+.2f} cm); breast-height circle {:.2f} cm, circle minus the "
          "ellipse prediction {:.2f} cm, corr(circle error, prediction) {:.2f}; ground error mean {:+.3f} m".format(
              len(rows), rms(err), 100 * err.mean(), rms(circ), rms(circ - pred), np.corrcoef(circ, pred)[0, 1],
              np.mean([r["ground_err"] for r in rows])))
    print("file                               tree     D     e  cov   err  circle  pred  ground  pts  sect_e  dist")
    for r in sorted(rows, key=lambda r: -abs(r["err"])):
        print("{:34s} {:4d} {:5.3f} {:5.3f} {:4.2f} {:5.1f} {:6.1f} {:5.1f} {:6.2f} {:5d} {:6.3f} {:5.1f}".format(
            r["file"][:34], r["tree"], r["D"], r["e"], r["coverage"], 100 * r["err"], 100 * r["circle_err"],
            100 * r["ellipse_pred"], r["ground_err"], r["slice_points"], r["section_e"], r["distance_m"]))


if __name__ == "__main__":
    main()
