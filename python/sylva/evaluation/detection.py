"""``sylva eval detection``: tree detection accuracy on simulated stands against ground truth.

For each stand (density x clutter level) the simulator generates a forest and the handheld
mapping walk's cloud. Two evaluations, as in the paper's Sec. 9.3:
- patches: 6 x 6 m patches cut from the map at random (the paper mimics the machine's local
  maps the same way), the local detector runs on each; truth = stems whose base lies in the
  patch at least 0.3 m from its border (a stem cut by the border is not a fair target);
  detections in that same inner area are scored.
- plot: the stand mode on the whole map; truth = every stem at least 1 m inside the stand.
A detection matches the nearest unmatched true stem within 0.5 m (x-y of the stem base).
Position error is the x-y distance of matched pairs; DBH error is over matched stems with
a true DBH >= 0.15 m and a fitted DBH.
"""
import json
import sys
import time

import numpy as np

TARGETS = {
    "patch_recall": 0.95,
    "patch_precision": 0.97,
    "position_error_m": 0.05,   # mean x-y error of matched stems
    "dbh_rmse_m": 0.02,
    "plot_recall": 0.93,
    "plot_precision": 0.97,
}

CLUTTER = {
    # bushes per ha, low branches per tree, logs per ha
    "low": (100.0, 1.0, 20.0),
    "medium": (300.0, 2.0, 40.0),
    "high": (700.0, 4.0, 80.0),
}


def match(det_xy, true_xy, max_dist=0.5):
    """Greedy nearest matching; returns list of (det_index, true_index, distance)."""
    pairs = []
    if len(det_xy) == 0 or len(true_xy) == 0:
        return pairs
    d = np.linalg.norm(det_xy[:, None, :] - true_xy[None, :, :], axis=2)
    order = np.argsort(d, axis=None)
    used_d, used_t = set(), set()
    for flat in order:
        i, j = np.unravel_index(flat, d.shape)
        if d[i, j] > max_dist:
            break
        if i in used_d or j in used_t:
            continue
        used_d.add(i)
        used_t.add(j)
        pairs.append((int(i), int(j), float(d[i, j])))
    return pairs


def make_stand(size_m, density, clutter, seed):
    from .. import sim

    cfg = sim.ForestConfig()
    cfg.size_x_m = size_m
    cfg.size_y_m = size_m
    cfg.density_trees_per_m2 = density
    cfg.bushes_per_ha, cfg.low_branches_per_tree, cfg.logs_per_ha = CLUTTER[clutter]
    cfg.clearing_size_m = 0.0
    cfg.seed = seed
    world = sim.ForestWorld.generate(cfg)
    walk = sim.HandheldWalkConfig()
    walk.lane_spacing_m = 6.0
    walk.seed = seed
    run = sim.simulate_handheld_walk(world, walk)
    return world, run.cloud


class Scores:
    def __init__(self):
        self.tp = self.fp = self.fn = 0
        self.pos_err = []
        self.dbh_err = []

    def add(self, det_xy, det_dbh, true_xy, true_dbh):
        pairs = match(det_xy, true_xy)
        self.tp += len(pairs)
        self.fp += len(det_xy) - len(pairs)
        self.fn += len(true_xy) - len(pairs)
        for i, j, dist in pairs:
            self.pos_err.append(dist)
            if true_dbh[j] >= 0.15 and np.isfinite(det_dbh[i]):
                self.dbh_err.append(det_dbh[i] - true_dbh[j])

    def summary(self):
        return {
            "true_positives": self.tp, "false_positives": self.fp, "false_negatives": self.fn,
            "recall": self.tp / max(1, self.tp + self.fn),
            "precision": self.tp / max(1, self.tp + self.fp),
            "position_error_m": float(np.mean(self.pos_err)) if self.pos_err else None,
            "position_error_p95_m": float(np.percentile(self.pos_err, 95)) if self.pos_err else None,
            "dbh_rmse_m": float(np.sqrt(np.mean(np.square(self.dbh_err)))) if self.dbh_err else None,
            "dbh_bias_m": float(np.mean(self.dbh_err)) if self.dbh_err else None,
            "dbh_count": len(self.dbh_err),
        }


def evaluate(stands, patches_per_stand=10, size_m=24.0, seed=1, log=sys.stderr):
    from .. import perception

    patch = Scores()
    plot = Scores()
    patch_times = []
    per_stand = []
    rng = np.random.default_rng(seed)
    for k, (density, clutter) in enumerate(stands):
        t0 = time.time()
        world, cloud = make_stand(size_m, density, clutter, seed + k)
        truth = world.trees_arrays()
        txy = np.asarray(truth["position"])[:, :2]
        tdbh = np.asarray(truth["dbh_m"])
        xyz = np.asarray(cloud.xyz)
        org = np.asarray(cloud.origin)
        t_sim = time.time() - t0
        # Stand mode on the whole plot.
        stand_cfg = perception.StandDetectorConfig()
        stand_cfg.detector.keep_unfitted_clusters = False  # the C++ default of the stand mode
        res = perception.StandDetector(stand_cfg).detect(cloud)
        arr = res.arrays()
        dxy = arr["positions"][:, :2]
        lo, hi = xyz[:, :2].min(axis=0) + org[:2] + 1.0, xyz[:, :2].max(axis=0) + org[:2] - 1.0
        tin = np.all((txy >= lo) & (txy <= hi), axis=1)
        din = np.all((dxy >= lo) & (dxy <= hi), axis=1)
        s_plot = Scores()
        for s in (plot, s_plot):
            s.add(dxy[din], arr["dbh_m"][din], txy[tin], tdbh[tin])
        # 6 x 6 m patches.
        det = perception.TreeDetector()
        s_patch = Scores()
        for _ in range(patches_per_stand):
            c = rng.uniform(lo + 3.0, hi - 3.0)
            m = np.all(np.abs(xyz[:, :2] + org[:2] - c) <= 3.0, axis=1)
            r = det.detect(xyz[m] + org)
            patch_times.append(r.stats["time_s"])
            a = r.arrays()
            inner = lambda p: np.all(np.abs(p - c) <= 2.7, axis=1)  # noqa: E731
            pd = a["positions"][:, :2]
            for s in (patch, s_patch):
                s.add(pd[inner(pd)], a["dbh_m"][inner(pd)], txy[inner(txy)], tdbh[inner(txy)])
        per_stand.append({"density_trees_per_m2": density, "clutter": clutter, "points": int(len(xyz)),
                          "sim_s": round(t_sim, 2), "plot_detect_s": round(res.time_s, 3),
                          "plot": s_plot.summary(), "patches": s_patch.summary()})
        print("eval detection: stand {} ({} trees/m2, {} clutter): plot recall {:.3f} precision {:.3f}; "
              "patch recall {:.3f} precision {:.3f}".format(
                  k, density, clutter, per_stand[-1]["plot"]["recall"], per_stand[-1]["plot"]["precision"],
                  per_stand[-1]["patches"]["recall"], per_stand[-1]["patches"]["precision"]), file=log, flush=True)
    p, q = patch.summary(), plot.summary()
    out = {
        "patches": p, "plot": q, "stands": per_stand,
        "patch_detect_time_s": {"mean": float(np.mean(patch_times)), "max": float(np.max(patch_times))},
        "targets": TARGETS,
    }
    out["meets_targets"] = {
        "patch_recall": p["recall"] >= TARGETS["patch_recall"],
        "patch_precision": p["precision"] >= TARGETS["patch_precision"],
        "position_error_m": p["position_error_m"] is not None and p["position_error_m"] <= TARGETS["position_error_m"],
        "dbh_rmse_m": p["dbh_rmse_m"] is not None and p["dbh_rmse_m"] <= TARGETS["dbh_rmse_m"],
        "plot_recall": q["recall"] >= TARGETS["plot_recall"],
        "plot_precision": q["precision"] >= TARGETS["plot_precision"],
    }
    return out


def _run(args):
    if args.quick:
        stands = [(0.1, "medium")]
        patches = 8
    else:
        stands = [(d, c) for d in (0.06, 0.12, 0.2) for c in ("low", "medium", "high")]
        patches = args.patches
    result = evaluate(stands, patches, args.size, args.seed)
    text = json.dumps(result, indent=2)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    print(text)
    return result


def register(subparsers):
    p = subparsers.add_parser("detection", help="tree detection precision/recall/position/DBH on simulated stands")
    p.add_argument("--json", help="write the results to this file")
    p.add_argument("--quick", action="store_true", help="one medium stand (CI)")
    p.add_argument("--size", type=float, default=24.0, help="stand edge in metres")
    p.add_argument("--patches", type=int, default=15, help="6 x 6 m patches per stand")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=_run)
