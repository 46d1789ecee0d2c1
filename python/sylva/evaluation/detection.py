"""``sylva eval detection``: tree detection accuracy on simulated stands against ground truth.

For each stand (density x clutter level) the simulator generates a forest and the handheld
mapping walk's cloud. Three evaluations (patches and plot as in the paper's Sec. 9.3):

- patches: 6 x 6 m patches cut from the map at random (the paper mimics the machine's local
  maps the same way), the local detector runs on each; truth = stems whose base lies in the
  patch at least 0.3 m from its border (a stem cut by the border is not a fair target);
  detections in that same inner area are scored.
- machine patches (paper Sec. 6, the local pipeline as it runs on the machine): an alley stand
  of the same density and clutter; the simulated HEAP (MuJoCo, sylva.sim.SimulatedMachine)
  stands in the alley 2.5-4 m before a target tree beside it; ``perception.scan_and_detect``
  turns the cabin +-30 deg around the expected tree (true position + 10 cm map noise) while
  the two cabin VLP-16 (one rolled 90 deg) scan, the machine's body in the beams; the scans
  are stitched from the joint state, self-filtered with the body shapes of the machine
  model, and the 6 x 6 m patch around the expected tree is detected. Truth = stems whose
  base lies in the patch at least 0.3 m from its border and that the local map sees (at
  least 30 map points within 5 cm of the true stem surface between 0.5 and 3 m); the
  stems in the patch the map does not see at all are counted separately (recall_all).
- plot: the stand mode on the whole map, as ``sylva detect --mode stand`` runs it on the cloud
  written as LAS (cli_runs); truth = every stem at least 1 m inside the stand.

"Seen on at least half the circumference": the arc coverage (36 bins of 10 degrees) of the
map points within 3 cm of the true stem circle between 1.2 and 1.4 m above its base; DBH
RMSE is given for stems >= 0.15 m with coverage >= 0.5 (the target's condition) and for all
matched stems >= 0.15 m.
A detection matches the nearest unmatched true stem within 0.5 m (x-y of the stem base).
Position error is the x-y distance of matched pairs; DBH error is over matched stems with
a true DBH >= 0.15 m and a fitted DBH.
"""
import json
import os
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

# Clutter levels: the simulator's presets (sim.ForestConfig.apply_clutter_level: bushes,
# low branches, logs, stumps and rocks), the same ones the C++ bench uses.
CLUTTER_LEVELS = ("none", "low", "medium", "high")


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
    """A simulated stand for the handheld-map evaluations: a `size_m` x `size_m` (m) stand of
    the simulator's default layout (an alley along x) at `density` (trees per m^2) with the
    `clutter` preset ("none", "low", "medium", "high"), generated from `seed` (int), and the
    handheld mapping walk's cloud over it (lanes 6 m apart). Returns (sylva.sim.ForestWorld,
    sylva.core.PointCloud; both in the world frame). ValueError for an unknown clutter level
    or a value out of range."""
    from .. import sim

    cfg = sim.ForestConfig()
    cfg.size_x_m = size_m
    cfg.size_y_m = size_m
    cfg.density_trees_per_m2 = density
    cfg.apply_clutter_level(clutter)
    cfg.clearing_size_m = 0.0
    cfg.seed = seed
    world = sim.ForestWorld.generate(cfg)
    walk = sim.HandheldWalkConfig()
    walk.lane_spacing_m = 6.0
    walk.seed = seed
    run = sim.simulate_handheld_walk(world, walk)
    return world, run.cloud


def stem_visibility(xyz, truth, idx, min_h=0.5, max_h=3.0):
    """Per true stem idx: (map points within 5 cm of its surface between min_h and max_h above
    its base, arc coverage of the points within 3 cm of its circle at 1.2-1.4 m)."""
    pos = np.asarray(truth["position"])
    bh = np.asarray(truth["breast_height_center"])
    base_z = np.asarray(truth["base_z"])
    r_true = 0.5 * np.asarray(truth["dbh_m"])
    counts, cover = [], []
    for j in idx:
        r = r_true[j]
        box = np.all(np.abs(xyz[:, :2] - pos[j]) <= r + 0.3, axis=1)
        p = xyz[box]
        h = p[:, 2] - base_z[j]
        axis = pos[j] + (bh[j, :2] - pos[j]) * (h / 1.3)[:, None]
        d = np.linalg.norm(p[:, :2] - axis, axis=1)
        near = (h >= min_h) & (h <= max_h) & (np.abs(d - r) <= 0.05)
        counts.append(int(np.count_nonzero(near)))
        ring = (h >= 1.2) & (h <= 1.4) & (np.abs(d - r) <= 0.03)
        ang = np.arctan2(p[ring, 1] - axis[ring, 1], p[ring, 0] - axis[ring, 0])
        bins = np.unique(np.floor((ang + np.pi) / (2 * np.pi) * 36).astype(int) % 36)
        cover.append(len(bins) / 36.0)
    return np.asarray(counts, dtype=int), np.asarray(cover)


def make_alley_world(size_m, density, clutter, seed):
    """A simulated alley stand for the machine patches: `size_m` x `size_m` (m), a 4 m alley
    along x through the middle, `density` (trees per m^2) beside it, the `clutter` preset,
    generated from `seed` (int). Returns the sylva.sim.ForestWorld. ValueError for an
    unknown clutter level or a value out of range."""
    from .. import sim

    cfg = sim.ForestConfig()
    cfg.size_x_m = size_m
    cfg.size_y_m = size_m
    cfg.density_trees_per_m2 = density
    cfg.layout = "alley"
    cfg.alley_width_m = 4.0
    cfg.apply_clutter_level(clutter)
    cfg.seed = seed
    return sim.ForestWorld.generate(cfg)


def _dump_sweep(path, r, world, expected, target, density, clutter, assembler_voxel_m, margin_m=0.6):
    """Saves what the detector and the scoring need of one sweep (npz): the local map inside
    the patch + margin (local frame), map_T_local, the expected tree, the truth near the patch.
    The detector crops to the patch first, so a replay on these points gives the same result."""
    half = 3.0 + margin_m
    loc = np.asarray(r.local_map.xyz) + np.asarray(r.local_map.origin)
    e = np.asarray(r.expected_in_local)
    keep = np.all(np.abs(loc[:, :2] - e) <= half, axis=1)
    trees = world.trees
    near = [t for t in trees if np.all(np.abs(np.asarray(t.position) - expected) <= half + 1.0)]
    np.savez_compressed(
        path, local_xyz=loc[keep], map_T_local=np.asarray(r.map_T_local), expected_map=np.asarray(expected),
        expected_in_local=e, target_id=int(target), density=float(density), clutter=str(clutter),
        sweep_status=str(r.sweep_status), assembler_voxel_m=float(assembler_voxel_m),
        tree_id=np.array([t.id for t in near], dtype=int),
        tree_position=np.array([t.position for t in near]).reshape(-1, 2),
        tree_base_z=np.array([t.base_z for t in near]),
        tree_breast_height_center=np.array([t.breast_height_center for t in near]).reshape(-1, 3),
        tree_dbh_m=np.array([t.dbh_m for t in near]),
        tree_ellipticity=np.array([t.ellipticity for t in near]),
        tree_ellipse_azimuth_rad=np.array([t.ellipse_azimuth_rad for t in near]))


def _score_patch(xyz_map, det_xy, det_dbh, expected, truth, scores, min_points=30):
    """Scores one machine patch (map frame): truth = stems with base in the patch >= 0.3 m from
    its border that the map sees; returns (tp, fp, fn, unseen) of the patch."""
    txy = np.asarray(truth["position"])
    tdbh = np.asarray(truth["dbh_m"])
    inner = lambda p: np.all(np.abs(p - expected) <= 2.7, axis=1)  # noqa: E731
    tin = np.flatnonzero(inner(txy)) if len(txy) else np.zeros(0, dtype=int)
    counts, cover = stem_visibility(xyz_map, truth, tin)
    seen = tin[counts >= min_points] if len(tin) else tin
    cov_seen = cover[counts >= min_points] if len(tin) else cover
    din = inner(det_xy) if len(det_xy) else np.zeros(0, dtype=bool)
    before = (scores.tp, scores.fp, scores.fn)
    scores.add(det_xy[din], det_dbh[din], txy[seen], tdbh[seen], cov_seen)
    unseen = int(len(tin) - len(seen))
    scores.unseen += unseen
    return scores.tp - before[0], scores.fp - before[1], scores.fn - before[2], unseen, tin, cover


def machine_patches(world, size_m, n, rng, scores, times, min_points=30, log=sys.stderr, dump_dir=None, tag="",
                    density=None, clutter=None, sweep_config=None):
    """The local pipeline on the simulated machine: n target trees beside the alley (along x
    through the stand centre), one sweep each. Adds to `scores`; returns per-patch records.
    With `dump_dir`, every sweep's patch is saved (see replay_machine_patches)."""
    from .. import perception, sim

    truth = world.trees_arrays()
    txy = np.asarray(truth["position"])
    tdbh = np.asarray(truth["dbh_m"])
    yc = 0.5 * size_m
    lateral = np.abs(txy[:, 1] - yc)
    cand = np.flatnonzero((lateral >= 2.0) & (lateral <= 4.5) & (txy[:, 0] >= 7.0) & (txy[:, 0] <= size_m - 4.0))
    if len(cand) == 0:
        return []
    picks = rng.choice(cand, size=min(n, len(cand)), replace=False)
    records = []
    for j in picks:
        along = rng.uniform(2.5, 4.0)
        mc = sim.SimulatedMachineConfig()
        mc.start_x_m = float(txy[j, 0] - along)
        mc.start_y_m = float(yc)
        mc.start_yaw_rad = 0.0
        mc.terrain_size_m = 30.0
        mc.seed = int(rng.integers(1, 1 << 30))
        machine = sim.SimulatedMachine(mc, world)
        expected = txy[j] + rng.normal(0.0, 0.1, 2)
        cfg = perception.MachineSweepConfig() if sweep_config is None else sweep_config
        r = perception.scan_and_detect(machine, expected, cfg)
        rec = {"tree": int(j), "sweep_status": r.sweep_status, "status": r.detection.status,
               "scans": r.assembly["scans"], "map_points": len(r.local_map), "self_filtered": r.self_filtered_points,
               "sweep_s": round(r.sweep_duration_s, 2), "detect_s": round(r.detect_time_s, 4),
               "detect_cpu_s": round(r.detect_cpu_s, 4)}
        if r.sweep_status != "ok":
            print("eval detection: machine patch tree {}: sweep {} ({})".format(j, r.sweep_status, r.message),
                  file=log, flush=True)
        if r.sweep_status not in ("ok", "timeout"):  # a timed-out sweep still detects on its scans
            records.append(rec)
            continue
        times.append((r.detect_time_s, r.detect_cpu_s))
        if dump_dir:
            import os

            os.makedirs(dump_dir, exist_ok=True)
            _dump_sweep(os.path.join(dump_dir, "{}tree{}.npz".format(tag, int(j))), r, world, expected, j,
                        density, clutter, cfg.assembler.voxel_size_m)
        T = np.asarray(r.map_T_local)
        loc = np.asarray(r.local_map.xyz) + np.asarray(r.local_map.origin)
        xyz = loc @ T[:3, :3].T + T[:3, 3]
        det = r.trees_in_map
        dxy = np.array([d.position[:2] for d in det]).reshape(-1, 2)
        ddbh = np.array([d.dbh_m for d in det])
        tp, fp, fn, unseen, tin, cover = _score_patch(xyz, dxy, ddbh, expected, truth, scores, min_points)
        tgt = r.target_in_map
        rec.update({"true_in_patch": int(len(tin)), "true_seen": int(len(tin) - unseen),
                    "tp": tp, "fp": fp, "fn": fn,
                    "target_error_m": None if tgt is None else float(np.linalg.norm(np.asarray(tgt.position[:2]) - txy[j])),
                    "target_dbh_error_m": None if tgt is None or not np.isfinite(tgt.dbh_m) else float(tgt.dbh_m - tdbh[j]),
                    "target_coverage": float(cover[list(tin).index(j)]) if j in tin else None})
        records.append(rec)
    return records


def first_point_voxel_mask(xyz, voxel_m):
    """The density cap of LocalMapAssembler / TreeDetector in numpy: keeps the first point
    (input order) of every voxel (grid anchored at the minimum corner)."""
    if voxel_m <= 0 or len(xyz) == 0:
        return np.ones(len(xyz), dtype=bool)
    q = np.floor((xyz - xyz.min(axis=0)) / voxel_m).astype(np.int64)
    key = q[:, 0] | (q[:, 1] << 21) | (q[:, 2] << 42)
    _, first = np.unique(key, return_index=True)
    mask = np.zeros(len(xyz), dtype=bool)
    mask[first] = True
    return mask


def replay_machine_patches(dump_dir, detector_config=None, patch_half_size_m=3.0, log=None, assembler_voxel_m=None):
    """Re-runs TreeDetector on machine patches saved by `machine_patches(dump_dir=...)` (no
    simulation: seconds instead of minutes per sweep) and scores them like the live run.
    Returns {"machine_patches": summary, "machine_patches_medium_clutter": ..., "patches": [...]}
    with per-patch true/detected stems (position and DBH errors) for the error analysis.
    Sweeps saved without the assembler's density cap (assembler voxel 0) get the cap
    `assembler_voxel_m` here (None: none), so one raw run serves several map settings."""
    import glob
    import os

    from .. import perception

    cfg = perception.MachineSweepConfig().detector if detector_config is None else detector_config
    total, medium = Scores(), Scores()
    records = []
    for path in sorted(glob.glob(os.path.join(dump_dir, "*.npz"))):
        z = np.load(path)
        e = np.asarray(z["expected_in_local"])
        h = patch_half_size_m
        c = perception.TreeDetectorConfig.from_yaml(cfg.to_yaml())
        c.crop_box_xy_m = [e[0] - h, e[1] - h, e[0] + h, e[1] + h]
        loc = np.asarray(z["local_xyz"])
        if assembler_voxel_m and float(z["assembler_voxel_m"]) == 0.0:
            loc = loc[first_point_voxel_mask(loc, assembler_voxel_m)]
        res = perception.TreeDetector(c).detect(loc, expected_xy=e)
        T = np.asarray(z["map_T_local"])
        xyz = loc @ T[:3, :3].T + T[:3, 3]
        a = res.arrays()
        dxy = a["positions"][:, :2] @ T[:2, :2].T + T[:2, 3] if len(a["positions"]) else np.zeros((0, 2))
        truth = {"position": z["tree_position"], "dbh_m": z["tree_dbh_m"], "base_z": z["tree_base_z"],
                 "breast_height_center": z["tree_breast_height_center"]}
        expected = np.asarray(z["expected_map"])
        clutter = str(z["clutter"])
        s = Scores()
        tp, fp, fn, unseen, tin, cover = _score_patch(xyz, dxy, a["dbh_m"], expected, truth, s)
        for acc in (total, medium) if clutter == "medium" else (total,):
            acc.tp += s.tp
            acc.fp += s.fp
            acc.fn += s.fn
            acc.unseen += s.unseen
            acc.pos_err += s.pos_err
            acc.dbh_err += s.dbh_err
            acc.dbh_err_all += s.dbh_err_all
            acc.coverage += s.coverage
        records.append({"file": os.path.basename(path), "density": float(z["density"]), "clutter": clutter,
                        "tp": tp, "fp": fp, "fn": fn, "unseen": unseen, "detect_s": res.stats["time_s"],
                        "detections": [{"xy": dxy[i].tolist(), "dbh_m": float(a["dbh_m"][i]),
                                        "source": res.trees[i].source}
                                       for i in range(len(dxy))],
                        "truth": [{"id": int(z["tree_id"][j]), "xy": z["tree_position"][j].tolist(),
                                   "dbh_m": float(z["tree_dbh_m"][j]), "coverage": float(cover[k]),
                                   "ellipticity": float(z["tree_ellipticity"][j])}
                                  for k, j in enumerate(tin)]})
        if log is not None:
            print("replay {}: tp {} fp {} fn {} unseen {}".format(os.path.basename(path), tp, fp, fn, unseen),
                  file=log, flush=True)
    return {"machine_patches": total.summary(), "machine_patches_medium_clutter": medium.summary(),
            "patches": records, "sweeps": len(records)}


class Scores:
    """Detection counts and errors accumulated over patches or plots: true / false positives
    and false negatives, the position errors (m) of matched pairs, the DBH errors (m, fitted
    minus true) of matched stems of at least 0.15 m (all of them, and those seen on at least
    half their circumference), the arc coverage of the true stems and the stems the map does
    not see at all (`unseen`, not false negatives). Its fields may be added up across
    instances (disjoint runs)."""
    def __init__(self):
        self.tp = self.fp = self.fn = 0
        self.pos_err = []
        self.dbh_err = []       # matched stems >= 0.15 m seen on >= half their circumference
        self.dbh_err_all = []   # matched stems >= 0.15 m
        self.coverage = []
        self.unseen = 0         # true stems in the area the map does not see (not in fn)

    def add(self, det_xy, det_dbh, true_xy, true_dbh, true_coverage=None):
        """Scores one area: the detections (`det_xy`: (N, 2) positions, m; `det_dbh`: (N,) DBH,
        m, NaN when not fitted) against the true stems in it (`true_xy`: (M, 2), m, same frame;
        `true_dbh`: (M,), m; `true_coverage`: (M,) arc coverage in [0, 1], None: fully seen).
        Detections match the nearest true stem within 0.5 m (match()); the counts and errors are
        added."""
        pairs = match(det_xy, true_xy)
        self.tp += len(pairs)
        self.fp += len(det_xy) - len(pairs)
        self.fn += len(true_xy) - len(pairs)
        cov = np.ones(len(true_xy)) if true_coverage is None else np.asarray(true_coverage)
        self.coverage.extend(cov.tolist())
        for i, j, dist in pairs:
            self.pos_err.append(dist)
            if true_dbh[j] >= 0.15 and np.isfinite(det_dbh[i]):
                self.dbh_err_all.append(det_dbh[i] - true_dbh[j])
                if cov[j] >= 0.5:
                    self.dbh_err.append(det_dbh[i] - true_dbh[j])

    def summary(self):
        """The figures as a dict: the counts, recall and precision, the mean and 95th-percentile
        position error (m), DBH RMSE and bias (m) with their counts (stems seen on at least half
        their circumference, and all matched stems), the median coverage, the unseen stems and
        recall_all (the unseen counted as missed). A figure without any sample is None."""
        return {
            "true_positives": self.tp, "false_positives": self.fp, "false_negatives": self.fn,
            "recall": self.tp / max(1, self.tp + self.fn),
            "precision": self.tp / max(1, self.tp + self.fp),
            "position_error_m": float(np.mean(self.pos_err)) if self.pos_err else None,
            "position_error_p95_m": float(np.percentile(self.pos_err, 95)) if self.pos_err else None,
            "dbh_rmse_m": float(np.sqrt(np.mean(np.square(self.dbh_err)))) if self.dbh_err else None,
            "dbh_bias_m": float(np.mean(self.dbh_err)) if self.dbh_err else None,
            "dbh_count": len(self.dbh_err),
            "dbh_rmse_all_m": float(np.sqrt(np.mean(np.square(self.dbh_err_all)))) if self.dbh_err_all else None,
            "dbh_bias_all_m": float(np.mean(self.dbh_err_all)) if self.dbh_err_all else None,
            "dbh_count_all": len(self.dbh_err_all),
            "coverage_median": float(np.median(self.coverage)) if self.coverage else None,
            "unseen_true_stems": self.unseen,
            "recall_all": self.tp / max(1, self.tp + self.fn + self.unseen),
        }


def _cli_stand_detection(cloud):
    """`sylva detect CLOUD --mode stand` on the cloud written as LAS; (detections, seconds)."""
    import shutil
    import tempfile

    from .. import io
    from .cli_runs import run_stand_detection

    d = tempfile.mkdtemp(prefix="sylva-eval-detection-")
    try:
        path = os.path.join(d, "cloud.las")
        io.write_point_cloud(path, cloud)
        det, seconds, _ = run_stand_detection(path, os.path.join(d, "detect"))
        return det, seconds
    finally:
        shutil.rmtree(d, ignore_errors=True)


def evaluate(stands, patches_per_stand=10, size_m=24.0, seed=1, log=sys.stderr, machine_patches_per_stand=0,
             machine_size_m=30.0, handheld=True, machine_dump_dir=None, machine_sweep_config=None):
    """stands: list of (density trees/m^2, clutter level). Handheld-map patches and the whole
    plot per stand (unless handheld=False); with machine_patches_per_stand > 0 also the local
    pipeline on the simulated machine in an alley stand of the same density and clutter
    (each sweep saved to machine_dump_dir when given, for replay_machine_patches)."""
    from .. import perception

    patch = Scores()
    plot = Scores()
    mpatch = Scores()
    patch_times = []
    machine_times = []
    per_stand = []
    rng = np.random.default_rng(seed)
    for k, (density, clutter) in enumerate(stands):
        row = {"density_trees_per_m2": density, "clutter": clutter}
        if handheld:
            t0 = time.time()
            world, cloud = make_stand(size_m, density, clutter, seed + k)
            truth = world.trees_arrays()
            txy = np.asarray(truth["position"])[:, :2]
            tdbh = np.asarray(truth["dbh_m"])
            xyz = np.asarray(cloud.xyz)
            org = np.asarray(cloud.origin)
            t_sim = time.time() - t0
            # Stand mode on the whole plot, as `sylva detect --mode stand` runs on the cloud's file.
            det, plot_s = _cli_stand_detection(cloud)
            arr = {"dbh_m": det["dbh_m"]}
            dxy = np.column_stack([det["x"], det["y"]])
            lo, hi = xyz[:, :2].min(axis=0) + org[:2] + 1.0, xyz[:, :2].max(axis=0) + org[:2] - 1.0
            tin = np.all((txy >= lo) & (txy <= hi), axis=1)
            din = np.all((dxy >= lo) & (dxy <= hi), axis=1)
            _, cov_all = stem_visibility(xyz + org, truth, np.arange(len(txy)))
            s_plot = Scores()
            for s in (plot, s_plot):
                s.add(dxy[din], arr["dbh_m"][din], txy[tin], tdbh[tin], cov_all[tin])
            # 6 x 6 m patches of the handheld map.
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
                    s.add(pd[inner(pd)], a["dbh_m"][inner(pd)], txy[inner(txy)], tdbh[inner(txy)], cov_all[inner(txy)])
            row.update({"points": int(len(xyz)), "sim_s": round(t_sim, 2), "plot_detect_s": round(plot_s, 3),
                        "plot": s_plot.summary(), "patches": s_patch.summary()})
        # The local pipeline on the simulated machine.
        if machine_patches_per_stand > 0:
            t1 = time.time()
            mworld = make_alley_world(machine_size_m, density, clutter, seed + 100 + k)
            s_m = Scores()
            recs = machine_patches(mworld, machine_size_m, machine_patches_per_stand, rng, s_m, machine_times, log=log,
                                   dump_dir=machine_dump_dir, tag="s{}_d{}_{}_".format(seed + 100 + k, density, clutter),
                                   density=density, clutter=clutter, sweep_config=machine_sweep_config)
            mpatch.tp += s_m.tp
            mpatch.fp += s_m.fp
            mpatch.fn += s_m.fn
            mpatch.unseen += s_m.unseen
            mpatch.pos_err += s_m.pos_err
            mpatch.dbh_err += s_m.dbh_err
            mpatch.dbh_err_all += s_m.dbh_err_all
            mpatch.coverage += s_m.coverage
            row["machine_patches"] = s_m.summary()
            row["machine_patch_runs"] = recs
            row["machine_s"] = round(time.time() - t1, 1)
        per_stand.append(row)
        msg = []
        if "plot" in row:
            msg.append("plot recall {:.3f} precision {:.3f}; patch recall {:.3f} precision {:.3f}".format(
                row["plot"]["recall"], row["plot"]["precision"], row["patches"]["recall"], row["patches"]["precision"]))
        if "machine_patches" in row:
            msg.append("machine recall {:.3f} precision {:.3f}".format(row["machine_patches"]["recall"],
                                                                      row["machine_patches"]["precision"]))
        print("eval detection: stand {} ({} trees/m2, {} clutter): {}".format(k, density, clutter, "; ".join(msg)),
              file=log, flush=True)
    p, q = patch.summary(), plot.summary()
    out = {"stands": per_stand, "targets": TARGETS}
    if handheld:
        out.update({"patches": p, "plot": q,
                    "patch_detect_time_s": ({"mean": float(np.mean(patch_times)), "max": float(np.max(patch_times))}
                                            if patch_times else None)})
        hm = [r["patches"] for r in per_stand if r["clutter"] == "medium"]
        if hm:
            out["patches_medium_clutter"] = _combine(hm)
    if machine_patches_per_stand > 0:
        out["machine_patches"] = mpatch.summary()
        mt = np.asarray(machine_times).reshape(-1, 2)
        # Assembly + self-filter + detection per sweep: wall time and process CPU time.
        out["machine_detect_time_s"] = ({"mean": float(mt[:, 0].mean()), "max": float(mt[:, 0].max()),
                                         "cpu_mean": float(mt[:, 1].mean()), "cpu_max": float(mt[:, 1].max())}
                                        if len(mt) else None)

    def meets(x, key, target_key, below=False):
        v = x.get(key)
        return v is not None and (v <= TARGETS[target_key] if below else v >= TARGETS[target_key])

    # The patch targets are for the medium clutter level; overall figures are reported too.
    out["meets_targets"] = {}
    if handheld:
        out["meets_targets"].update({
            "patch_recall": meets(p, "recall", "patch_recall"),
            "patch_precision": meets(p, "precision", "patch_precision"),
            "position_error_m": meets(p, "position_error_m", "position_error_m", True),
            "dbh_rmse_m": meets(p, "dbh_rmse_m", "dbh_rmse_m", True),
            "plot_recall": meets(q, "recall", "plot_recall"),
            "plot_precision": meets(q, "precision", "plot_precision"),
        })
    if machine_patches_per_stand > 0:
        mm = out["machine_patches"]
        out["meets_targets"].update({
            "machine_patch_recall": meets(mm, "recall", "patch_recall"),
            "machine_patch_precision": meets(mm, "precision", "patch_precision"),
            "machine_position_error_m": meets(mm, "position_error_m", "position_error_m", True),
            "machine_dbh_rmse_m": meets(mm, "dbh_rmse_m", "dbh_rmse_m", True),
        })
        med = [r["machine_patches"] for r in per_stand if r["clutter"] == "medium"]
        if med:
            out["machine_patches_medium_clutter"] = _combine(med)
    return out


def _combine(summaries):
    """Pools Scores.summary() dicts of disjoint runs (counts add; means and RMSEs are
    re-weighted by their counts; percentiles cannot be pooled and are left out)."""
    tp = sum(x["true_positives"] for x in summaries)
    fp = sum(x["false_positives"] for x in summaries)
    fn = sum(x["false_negatives"] for x in summaries)
    unseen = sum(x.get("unseen_true_stems", 0) for x in summaries)

    def wmean(key, nkey):
        pairs = [(x[key], x[nkey]) for x in summaries if x.get(key) is not None and x[nkey]]
        n = sum(c for _, c in pairs)
        return (sum(v * c for v, c in pairs) / n) if n else None

    def wrms(key, nkey):
        pairs = [(x[key], x[nkey]) for x in summaries if x.get(key) is not None and x[nkey]]
        n = sum(c for _, c in pairs)
        return float(np.sqrt(sum(v * v * c for v, c in pairs) / n)) if n else None

    return {"true_positives": tp, "false_positives": fp, "false_negatives": fn,
            "recall": tp / max(1, tp + fn), "precision": tp / max(1, tp + fp),
            "position_error_m": wmean("position_error_m", "true_positives"),
            "dbh_rmse_m": wrms("dbh_rmse_m", "dbh_count"), "dbh_bias_m": wmean("dbh_bias_m", "dbh_count"),
            "dbh_count": sum(x["dbh_count"] for x in summaries),
            "dbh_rmse_all_m": wrms("dbh_rmse_all_m", "dbh_count_all"),
            "dbh_bias_all_m": wmean("dbh_bias_all_m", "dbh_count_all"),
            "dbh_count_all": sum(x.get("dbh_count_all", 0) for x in summaries),
            "unseen_true_stems": unseen, "recall_all": tp / max(1, tp + fn + unseen)}


def merge(results):
    """Merges evaluate() results of disjoint stand lists (e.g. one process per density)."""
    stands = [s for r in results for s in r["stands"]]
    out = {"stands": stands, "targets": TARGETS}
    if all("patches" in s for s in stands):
        out["patches"] = _combine([s["patches"] for s in stands])
        out["plot"] = _combine([s["plot"] for s in stands])
        out["patches_medium_clutter"] = _combine([s["patches"] for s in stands if s["clutter"] == "medium"])
    if all("machine_patches" in s for s in stands):
        out["machine_patches"] = _combine([s["machine_patches"] for s in stands])
        med = [s["machine_patches"] for s in stands if s["clutter"] == "medium"]
        if med:
            out["machine_patches_medium_clutter"] = _combine(med)
    return out


def _emit(res, path):
    text = json.dumps(res, indent=2)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    print(text)
    return res


def _run(args):
    if args.merge:
        return _emit(merge([json.load(open(f)) for f in args.merge]), args.json)
    if args.replay:
        cfg = None
        if args.config:
            from .. import perception

            cfg = perception.TreeDetectorConfig.from_yaml(open(args.config).read())
        res = replay_machine_patches(args.replay, cfg, log=sys.stderr, assembler_voxel_m=args.assembler_voxel)
        if not args.per_patch:
            res.pop("patches")
        return _emit(res, args.json)
    if args.quick:
        stands = [(0.1, "medium")]
        patches = 8
        machine = min(args.machine_patches, 3)
    else:
        dens = [float(x) for x in args.densities.split(",")]
        clut = args.clutter.split(",")
        for c in clut:
            if c not in CLUTTER_LEVELS:
                raise ValueError("--clutter: unknown level '{}' (one of {})".format(c, ", ".join(CLUTTER_LEVELS)))
        stands = [(d, c) for d in dens for c in clut]
        patches = args.patches
        machine = args.machine_patches
    result = evaluate(stands, patches, args.size, args.seed, machine_patches_per_stand=machine,
                      handheld=not args.machine_only, machine_dump_dir=args.machine_dump)
    return _emit(result, args.json)


def register(subparsers):
    """Adds ``sylva eval detection`` to the evaluation sub-verbs (`subparsers`)."""
    p = subparsers.add_parser("detection", help="tree detection precision/recall/position/DBH on simulated stands")
    p.add_argument("--json", help="write the results to this file")
    p.add_argument("--quick", action="store_true", help="one medium stand (CI)")
    p.add_argument("--size", type=float, default=24.0, help="stand edge in metres")
    p.add_argument("--patches", type=int, default=15, help="6 x 6 m patches per stand")
    p.add_argument("--machine-patches", type=int, default=4,
                   help="sweeps of the simulated machine per stand (local pipeline on machine scans; 0 = off)")
    p.add_argument("--machine-only", action="store_true",
                   help="only the machine patches (no handheld map, no whole plot)")
    p.add_argument("--machine-dump", metavar="DIR", help="save every sweep's patch to DIR (for --replay)")
    p.add_argument("--replay", metavar="DIR",
                   help="re-run the detector on the sweeps saved in DIR (no simulation) and score them")
    p.add_argument("--config", metavar="YAML", help="with --replay: TreeDetectorConfig YAML to use")
    p.add_argument("--per-patch", action="store_true", help="with --replay: per-patch detections and truth")
    p.add_argument("--assembler-voxel", type=float, default=None,
                   help="with --replay: density cap (m) applied to sweeps saved without one")
    p.add_argument("--densities", default="0.06,0.12,0.2", help="stand densities (trees/m^2), comma separated")
    p.add_argument("--clutter", default="low,medium,high", help="clutter levels, comma separated")
    p.add_argument("--merge", nargs="+", help="merge the JSON results of disjoint runs instead of running")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=_run)
