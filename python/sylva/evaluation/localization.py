"""``sylva eval localization``: map-based localization on simulated machine drives.

A simulated stand is mapped by a handheld walk (the prior map, paper Sec. 3.1); the
harvester then drives out along the forest alley and back (150-250 m) with the 64-beam
LiDAR on its back, facing rearwards with ~180 deg of view (the cabin hides the rest), and
a drifting odometry. Every scan is localized by the IcpLocalizer (deskew, point-to-plane
ICP, health checks) and compared with the simulated ground truth. Health: a ground-only
clearing and a crowd of unmapped people-like cylinders must be flagged as low confidence
instead of jumping; re-localization from 5 m / 90 deg off must succeed in >= 95 % of the
trials. Real data: spanner_mls_sparse.las registered against a perturbed copy of itself.
Targets: mean error <= 0.05 m, max <= 0.20 m, >= 20 Hz on one core.
"""
import math
import os
import sys
import time

import numpy as np

from . import emit_result

SENSOR_MOUNT = (-1.2, 0.0, 3.0)  # sensor on the cabin's back, ~3 m up (paper Fig. heap_back)
MACHINE_FOV_RAD = math.pi        # ~180 deg visible, centred on the rear
SPEED_MPS = 0.8                  # HEAP in a stand, paper Sec. 9.1


def _sylva():
    import sylva

    return sylva


def make_world(size_x, size_y, seed, layout="alley", density=0.1, clutter="medium"):
    """A simulated stand of `size_x` x `size_y` m (`layout`, `density` trees/m^2, `clutter`),
    seeded by `seed`.
    """
    sim = _sylva().sim
    fc = sim.ForestConfig()
    fc.size_x_m = size_x
    fc.size_y_m = size_y
    fc.layout = layout
    fc.density_trees_per_m2 = density
    fc.apply_clutter_level(clutter)
    fc.seed = seed
    return sim.ForestWorld.generate(fc)


def build_map(world, seed, keyframe_spacing_m=3.0):
    """The prior map: a handheld mapping walk (world frame = map frame)."""
    sim = _sylva().sim
    walk = sim.HandheldWalkConfig()
    walk.keyframe_spacing_m = keyframe_spacing_m
    walk.voxel_size_m = 0.1
    walk.seed = seed
    run = sim.simulate_handheld_walk(world, walk)
    return run.cloud


def alley_path(world, margin_m=5.0, lane_offset_m=0.8, step_m=0.05):
    """Out along the alley on one lane, a U-turn, back on the other: (x, y, heading) samples."""
    p0 = np.asarray(world.alley_point(), dtype=float)
    d = np.asarray(world.alley_direction(), dtype=float)
    n = np.array([-d[1], d[0]])
    cfg = world.config
    half = 0.5 * (cfg.size_x_m if abs(d[0]) > abs(d[1]) else cfg.size_y_m) - margin_m
    pts = []
    for s in np.arange(-half, half, step_m):
        pts.append(p0 + s * d - lane_offset_m * n)
    for a in np.arange(0.0, math.pi, step_m / lane_offset_m):
        pts.append(p0 + half * d + lane_offset_m * (math.sin(a) * d - math.cos(a) * n))
    for s in np.arange(half, -half, -step_m):
        pts.append(p0 + s * d + lane_offset_m * n)
    pts = np.array(pts)
    seg = np.diff(pts, axis=0)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    heading = np.append(heading, heading[-1])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
    return pts, heading, s


def sensor_pose(world, xy, heading):
    """Sensor pose of the machine at (x, y, heading): base on the terrain, roll/pitch from its slope."""
    core = _sylva().core
    gx, gy = world.terrain_gradient(float(xy[0]), float(xy[1]))
    ch, sh = math.cos(heading), math.sin(heading)
    pitch = -math.atan(gx * ch + gy * sh)  # REP 103: nose up is negative pitch
    roll = math.atan(-gx * sh + gy * ch)
    base = core.Pose3.from_rpy([float(xy[0]), float(xy[1]), world.terrain_height(float(xy[0]), float(xy[1]))],
                               roll, pitch, heading)
    mount = core.Pose3.from_rpy(list(SENSOR_MOUNT), 0.0, 0.0, math.pi)
    return base * mount


def simulate_drive(world, seed, length_m=None, spacing_m=1.0, extra=None, odometry_noise=True):
    """Scans along the alley path with ground truth and a drifting odometry.

    `extra(k, truth_pose)` may return extra primitives (unmapped objects) for scan k."""
    sylva = _sylva()
    sim, core = sylva.sim, sylva.core
    model = sim.LidarModel.ouster_os1_64()
    model.horizontal_fov_rad = MACHINE_FOV_RAD
    lidar = sim.LidarSimulator(model)
    pts, heading, s = alley_path(world)
    total = s[-1] if length_m is None else min(length_m, s[-1])
    sweep = 1.0 / model.rate_hz
    cols = int(round(model.horizontal_samples * MACHINE_FOV_RAD / (2 * math.pi)))
    last_col_s = sweep * (max(cols, 1) - 1) / model.horizontal_samples
    rng = np.random.default_rng(seed)
    out = {"scans": [], "time_s": [], "truth": [], "truth_end": [], "odometry": [], "sweep_end_s": last_col_s}

    def at(dist):
        i = int(np.clip(np.searchsorted(s, dist), 0, len(s) - 1))
        return sensor_pose(world, pts[i], heading[i])

    odo = None
    prev = None
    for k, dist in enumerate(np.arange(0.0, total, spacing_m)):
        t = dist / SPEED_MPS
        start = at(dist)
        end = at(dist + SPEED_MPS * last_col_s)
        prims = extra(k, start) if extra else []
        scan = lidar.scan(world, start, end, seed=int(seed * 100003 + k), frame="sensor", start_time_s=t,
                          extra_primitives=prims)
        if odo is None:
            odo = start
        else:
            delta = prev.inverse() * start
            if odometry_noise:
                # Wheel/IMU odometry: 1 % scale error, 2 % random translation, yaw noise + bias.
                m = delta.matrix()
                step = np.linalg.norm(m[:3, 3])
                tr = m[:3, 3] * 1.01 + rng.normal(0.0, 0.02 * step, 3) * np.array([1.0, 1.0, 0.2])
                r, p, y = delta.rpy()
                y += rng.normal(0.0, 0.003 * step) + 0.002 * step
                delta = core.Pose3.from_rpy(tr.tolist(), r + rng.normal(0, 0.0005), p + rng.normal(0, 0.0005), y)
            odo = odo * delta
        prev = start
        out["scans"].append(scan.cloud)
        out["time_s"].append(t)
        out["truth"].append(start)
        out["truth_end"].append(end)
        out["odometry"].append(odo)
    out["length_m"] = float(total)
    return out


def _pose_errors(a, b):
    ma, mb = a.matrix(), b.matrix()
    dt = float(np.linalg.norm(ma[:3, 3] - mb[:3, 3]))
    r = ma[:3, :3].T @ mb[:3, :3]
    ang = float(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))))
    return dt, ang


def run_localizer(vm, drive, start_pose=None, config=None):
    """Localizes every scan of `drive` after the first in the VoxelMap `vm` with an
    IcpLocalizer (`config`, default settings), from `start_pose` (default: the true first
    pose); returns one row of figures per scan (errors against the truth, times).
    """
    loc = _sylva().localization
    lz = loc.IcpLocalizer(vm, config or loc.IcpLocalizerConfig())
    lz.initialize(start_pose or drive["truth"][0], drive["time_s"][0], drive["odometry"][0])
    rows = []
    for k in range(1, len(drive["scans"])):
        # CPU time of this thread: the online path is single-threaded, so this is the
        # one-core cost, independent of how many other processes share the machine.
        c0 = time.thread_time()
        r = lz.update(drive["scans"][k], drive["time_s"][k], drive["odometry"][k])
        cpu_ms = 1000.0 * (time.thread_time() - c0)
        e, a = _pose_errors(r.pose, drive["truth"][k])
        eo, _ = _pose_errors(drive["odometry"][k], drive["truth"][k])
        jump = _pose_errors(r.pose, r.prediction)[0]
        rows.append({"k": k, "status": r.status_name, "icp": r.icp.status_name, "error_m": e, "yaw_error_rad": a,
                     "odometry_error_m": eo, "time_ms": r.time_ms, "cpu_ms": cpu_ms, "points": r.scan_points_used,
                     "inlier_ratio": r.icp.inlier_ratio, "rmse_m": r.icp.rmse_m, "sweep_estimated": r.sweep_estimated,
                     "dz_m": float(np.asarray(r.pose.translation)[2] - np.asarray(drive["truth"][k].translation)[2]),
                     "min_t_info": float(r.icp.translation_eigenvalues[0]),
                     "correction_m": jump})
    return rows


def _summary(rows):
    err = np.array([r["error_m"] for r in rows])
    ok = [r for r in rows if r["status"] == "ok"]
    t = np.array([r["time_ms"] for r in rows])
    c = np.array([r["cpu_ms"] for r in rows])
    return {"scans": len(rows), "ok": len(ok), "flagged": len(rows) - len(ok),
            "error_m_mean": float(err.mean()), "error_m_max": float(err.max()),
            "error_m_p95": float(np.percentile(err, 95)),
            "yaw_error_deg_max": float(np.degrees(max(r["yaw_error_rad"] for r in rows))),
            "odometry_error_m_final": float(rows[-1]["odometry_error_m"]),
            "time_ms_mean": float(t.mean()), "time_ms_p95": float(np.percentile(t, 95)),
            "time_ms_max": float(t.max()), "rate_hz_mean": float(1000.0 / t.mean()),
            "cpu_ms_mean": float(c.mean()), "cpu_ms_p95": float(np.percentile(c, 95)), "cpu_ms_max": float(c.max()),
            "rate_hz_one_core": float(1000.0 / c.mean()),
            "scan_points_mean": float(np.mean([r["points"] for r in rows]))}


def people_crowd(k_from, k_to, seed):
    """Unmapped people (0.25 m radius, 1.8 m tall) crowding the rear view for scans k_from..k_to."""
    sylva = _sylva()
    sim = sylva.sim
    rng = np.random.default_rng(seed)
    cache = {}

    def extra(k, pose):
        if not (k_from <= k <= k_to):
            return []
        prims = []
        for _ in range(40):
            az = rng.uniform(-0.5 * math.pi, 0.5 * math.pi)  # in the FOV: sensor +x is the machine's rear
            r = rng.uniform(2.5, 7.0)
            w = pose.transform([r * math.cos(az), r * math.sin(az), 0.0])
            g = cache["world"].terrain_height(float(w[0]), float(w[1]))
            prims.append(sim.Primitive.cylinder([w[0], w[1], g], [w[0], w[1], g + 1.8], 0.25))
        return prims

    return extra, cache


def relocalization_trials(vm, drive, trials, seed, offset_m=5.0, yaw_offset_rad=math.pi / 2):
    """`trials` re-localizations of random scans of `drive` in `vm` from a guess `offset_m` (m)
    and `yaw_offset_rad` off the truth; returns the success rate (within 0.2 m and 2 deg),
    statuses and times.
    """
    sylva = _sylva()
    loc, core = sylva.localization, sylva.core
    reloc = loc.Relocalizer(vm)
    rng = np.random.default_rng(seed)
    res = []
    for _ in range(trials):
        k = int(rng.integers(0, len(drive["scans"])))
        scan = drive["scans"][k]
        ts = np.asarray(scan.timestamp)
        motion = loc.SensorMotion(drive["truth"][k], drive["time_s"][k], drive["truth_end"][k],
                                  float(ts.max()) if ts.max() > drive["time_s"][k] else drive["time_s"][k] + 1e-3)
        scan = loc.deskew_scan(scan, motion, drive["time_s"][k])
        truth = drive["truth"][k]
        a = rng.uniform(0, 2 * math.pi)
        dyaw = yaw_offset_rad * (1 if rng.uniform() < 0.5 else -1)
        # Heading error about the world z (keeps roll/pitch), position error in a random direction.
        g = core.Pose3.from_rpy([0.0, 0.0, 0.0], 0.0, 0.0, dyaw) * truth
        g.translation = np.asarray(truth.translation) + np.array([offset_m * math.cos(a), offset_m * math.sin(a), 0.0])
        r = reloc.relocalize(scan, g)
        e, ang = _pose_errors(r.pose, truth)
        res.append({"k": k, "status": r.status_name, "error_m": e, "yaw_error_rad": ang, "time_ms": r.time_ms,
                    "success": bool(r.ok() and e < 0.2 and ang < math.radians(2.0))})
    return {"trials": trials, "offset_m": offset_m, "yaw_offset_deg": math.degrees(yaw_offset_rad),
            "success_rate": float(np.mean([x["success"] for x in res])),
            "statuses": {s: sum(1 for x in res if x["status"] == s) for s in sorted({x["status"] for x in res})},
            "time_ms_mean": float(np.mean([x["time_ms"] for x in res])),
            "error_m_median_success": float(np.median([x["error_m"] for x in res if x["success"]])) if any(
                x["success"] for x in res) else None}


def real_data_registration(path, seed=1):
    """Registers a real MLS cloud against a perturbed, differently sampled copy of itself."""
    sylva = _sylva()
    loc, core, sio = sylva.localization, sylva.core, sylva.io
    cloud = sio.read_point_cloud(path)
    xyz = np.asarray(cloud.xyz)
    rng = np.random.default_rng(seed)
    target = xyz[0::2]
    source = xyz[1::2] + rng.normal(0.0, 0.01, xyz[1::2].shape)  # other points + 1 cm noise
    truth = core.Pose3.from_rpy([0.6, -0.4, 0.15], 0.02, -0.015, math.radians(8.0))
    # The source in the "sensor" frame: the inverse of truth applied, so aligning recovers truth.
    m = truth.inverse().matrix()
    src = loc.voxel_downsample(source @ m[:3, :3].T + m[:3, 3], 0.3)
    t0 = time.perf_counter()
    vm = loc.VoxelMap.from_points(target)
    build_s = time.perf_counter() - t0
    cfg = loc.IcpConfig()
    cfg.max_correspondence_distance_m = 1.5
    cfg.max_iterations = 50
    t0 = time.perf_counter()
    r = loc.PointToPlaneIcp(cfg).align(vm, src, core.Pose3())
    icp_ms = 1000 * (time.perf_counter() - t0)
    e, ang = _pose_errors(r.pose, truth)
    return {"file": os.path.basename(path), "points": int(len(xyz)), "map_voxels": int(vm.size),
            "source_points": int(len(src)), "applied_translation_m": [0.6, -0.4, 0.15],
            "applied_rpy_deg": [math.degrees(v) for v in (0.02, -0.015, math.radians(8.0))],
            "recovered_translation_m": [float(v) for v in r.pose.translation],
            "recovered_rpy_deg": [float(math.degrees(v)) for v in r.pose.rpy()],
            "translation_error_m": e, "rotation_error_deg": math.degrees(ang), "status": r.status_name,
            "iterations": r.iterations, "inlier_ratio": r.inlier_ratio,
            "rmse_m": r.rmse_m, "sigma_xyz_m": [float(math.sqrt(r.covariance[i, i])) for i in range(3)],
            "map_build_s": build_s, "icp_ms": icp_ms}


def evaluate(quick=False, seed=11, real_dir=None, log=print):
    """The localization evaluation (one stand when `quick`, else two; real-data registration
    when `real_dir` holds the shared scans); returns the figures, logging progress with `log`.
    """
    loc = _sylva().localization
    result = {"machine": "Debian 12, 2 cores (shared)", "quick": quick}
    stands = [(60.0, 30.0)] if quick else [(100.0, 30.0), (110.0, 30.0)]
    drives = []
    for i, (sx, sy) in enumerate(stands):
        t0 = time.perf_counter()
        world = make_world(sx, sy, seed + i)
        vm = loc.VoxelMap.build(build_map(world, seed + i))
        crowd, cache = people_crowd(40, 55, seed + i)
        cache["world"] = world
        drive = simulate_drive(world, seed + 7 * i)
        sim_s = time.perf_counter() - t0
        rows = run_localizer(vm, drive)
        s = _summary(rows)
        s.update({"stand_m": [sx, sy], "drive_length_m": drive["length_m"], "map_voxels": vm.size, "setup_s": sim_s})
        log("localization: stand {}x{} drive {:.0f} m: mean {:.3f} m max {:.3f} m, {:.1f} ms/scan wall, "
            "{:.1f} ms/scan CPU".format(sx, sy, drive["length_m"], s["error_m_mean"], s["error_m_max"],
                                        s["time_ms_mean"], s["cpu_ms_mean"]))
        drives.append(s)
        if i == 0:
            # Health 1: a crowd of unmapped people-like cylinders for scans 40..55.
            crowd_drive = simulate_drive(world, seed + 7 * i, length_m=70.0, extra=crowd)
            crows = run_localizer(vm, crowd_drive)
            stretch = [r for r in crows if 40 <= r["k"] <= 55]
            after = [r for r in crows if r["k"] > 58]
            result["crowd"] = {"scans_in_crowd": len(stretch),
                               "flagged_in_crowd": sum(1 for r in stretch if r["status"] != "ok"),
                               "ok_in_crowd_error_m_max": max([r["error_m"] for r in stretch if r["status"] == "ok"],
                                                              default=None),
                               "error_m_max_in_crowd": max(r["error_m"] for r in stretch),
                               "max_correction_when_flagged_m": max(
                                   [r["correction_m"] for r in stretch if r["status"] != "ok"], default=0.0),
                               "error_m_max_after": max([r["error_m"] for r in after], default=None),
                               "ok_after": sum(1 for r in after if r["status"] == "ok"), "scans_after": len(after)}
            log("localization: crowd {}".format(result["crowd"]))
            # Re-localization from 5 m / 90 deg.
            result["relocalization"] = relocalization_trials(vm, drive, 60 if quick else 100, seed)
            log("localization: relocalization {}".format(result["relocalization"]))
    result["drives"] = drives
    allm = [d["error_m_mean"] for d in drives]
    result["error_m_mean"] = float(np.mean(allm))
    result["error_m_max"] = float(max(d["error_m_max"] for d in drives))
    result["time_ms_mean"] = float(np.mean([d["time_ms_mean"] for d in drives]))
    result["rate_hz_mean"] = 1000.0 / result["time_ms_mean"]
    result["cpu_ms_mean"] = float(np.mean([d["cpu_ms_mean"] for d in drives]))
    result["rate_hz_one_core"] = 1000.0 / result["cpu_ms_mean"]

    # Health 2: a clearing with only ground in view, starting 0.3 m off.
    world = make_world(40.0, 40.0, seed + 50, layout="uniform", density=1e-6, clutter="none")
    vm = loc.VoxelMap.build(build_map(world, seed + 50, keyframe_spacing_m=5.0))
    drive = simulate_drive(world, seed + 51, length_m=15.0)
    start = drive["truth"][0] * _sylva().core.Pose3.from_rpy([0.3, 0.0, 0.0], 0, 0, 0)
    rows = run_localizer(vm, drive, start_pose=start)
    result["clearing"] = {"scans": len(rows), "flagged": sum(1 for r in rows if r["status"] != "ok"),
                          "max_correction_when_flagged_m": max(
                              [r["correction_m"] for r in rows if r["status"] != "ok"], default=0.0),
                          "min_translation_information_max": max(r["min_t_info"] for r in rows),
                          "error_m_max": max(r["error_m"] for r in rows)}
    log("localization: clearing {}".format(result["clearing"]))

    from .real_mapping import real_data_dir  # one search for ../shared/data/real for every evaluation

    real_dir = real_dir or real_data_dir() or "../shared/data/real"
    path = os.path.join(real_dir, "spanner_mls_sparse.las")
    if os.path.isfile(path):
        result["real_data"] = real_data_registration(path)
        log("localization: real data {}".format(result["real_data"]))
    else:
        result["real_data"] = {"skipped": "no {}".format(path)}

    rl = result["relocalization"]
    result["targets"] = {
        "error_m_mean<=0.05": result["error_m_mean"] <= 0.05,
        "error_m_max<=0.20": result["error_m_max"] <= 0.20,
        # CPU time per scan of the single-threaded online path: the one-core rate (the wall
        # time depends on what else runs on the machine).
        "rate_hz_one_core>=20": result["rate_hz_one_core"] >= 20.0,
        "relocalization>=0.95": rl["success_rate"] >= 0.95,
        "clearing_flagged": result["clearing"]["flagged"] >= 0.5 * result["clearing"]["scans"]
        and result["clearing"]["max_correction_when_flagged_m"] < 1e-9,
        "crowd_no_jump": result["crowd"]["error_m_max_in_crowd"] <= 0.5,
    }
    result["all_targets_met"] = all(result["targets"].values())
    return result


def _markdown(result):
    lines = ["| drive | stand (m) | length (m) | scans ok | error mean / p95 / max (m) | yaw max (deg) | "
             "CPU ms/scan mean / p95 | one-core Hz | wall ms/scan |",
             "|---|---|---|---|---|---|---|---|---|"]
    for i, d in enumerate(result["drives"]):
        lines.append("| {} | {:.0f} x {:.0f} | {:.1f} | {}/{} | {:.3f} / {:.3f} / {:.3f} | {:.2f} | {:.1f} / {:.1f} | {:.0f} | "
                     "{:.1f} |".format(i + 1, d["stand_m"][0], d["stand_m"][1], d["drive_length_m"], d["ok"], d["scans"],
                                       d["error_m_mean"], d["error_m_p95"], d["error_m_max"], d["yaw_error_deg_max"],
                                       d["cpu_ms_mean"], d["cpu_ms_p95"], d["rate_hz_one_core"], d["time_ms_mean"]))
    rl, cr, cl = result["relocalization"], result["crowd"], result["clearing"]
    med = rl["error_m_median_success"]
    after = cr["error_m_max_after"]
    lines += ["", "re-localization ({:.0f} m / {:.0f} deg): {:.0f}/{} = {:.3f}, statuses {}, median error {} m, "
              "{:.0f} ms mean".format(rl["offset_m"], rl["yaw_offset_deg"], rl["success_rate"] * rl["trials"], rl["trials"],
                                     rl["success_rate"], rl["statuses"], "-" if med is None else "{:.3f}".format(med),
                                     rl["time_ms_mean"]),
              "crowd: {} of {} scans flagged, max error in the crowd {:.3f} m, after it {} m".format(
                  cr["flagged_in_crowd"], cr["scans_in_crowd"], cr["error_m_max_in_crowd"],
                  "-" if after is None else "{:.3f}".format(after)),
              "clearing: {} of {} scans flagged, max correction when flagged {:.3g} m".format(
                  cl["flagged"], cl["scans"], cl["max_correction_when_flagged_m"])]
    rd = result.get("real_data", {})
    if "translation_error_m" in rd:
        lines.append("real data ({}): translation error {:.4f} m, rotation error {:.4f} deg, {}".format(
            rd["file"], rd["translation_error_m"], rd["rotation_error_deg"], rd["status"]))
    lines += ["", "targets: " + ", ".join("{} {}".format(k, "met" if v else "NOT met") for k, v in result["targets"].items())]
    return "\n".join(lines) + "\n"


def _run(args):
    t0 = time.perf_counter()
    result = evaluate(quick=args.quick, seed=args.seed, log=lambda m: print(m, file=sys.stderr, flush=True))
    result["wall_s"] = time.perf_counter() - t0
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    """Adds ``sylva eval localization`` to the evaluation sub-verbs."""
    p = eval_subparsers.add_parser("localization", help="map-based localization on simulated drives (+ health, "
                                   "re-localization, real-data registration)", description=__doc__)
    p.add_argument("--json", help="write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="one 60 m stand, 60 re-localization trials")
    p.add_argument("--seed", type=int, default=11)
    p.set_defaults(func=_run)
