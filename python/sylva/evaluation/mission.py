"""``sylva eval mission``: the whole simulated mission over a matrix of stands.

Cells: stand layouts (alley, unstructured, uniform) x densities (0.05-0.3 trees/m^2, the
paper's planning range), several seeds each. Per seed the demo's pipeline runs unchanged:
the stand, the handheld mapping walk, the maps, the whole-stand detection and its stems in
the planning layers, the start nearest the layout's preferred one (the alley's end, the
unstructured stand's clearing, the uniform stand's centre; from the stand's edges and
corners when no tree is reachable from there) with the selection of --trees reachable trees
from it (demo_mission.choose_start_and_select over the library's
sylva.mission.find_start_and_targets), and the mission on the MuJoCo
machine through the state estimator, localized by ICP of its scans in the mapping cloud
after re-localizing at the start.

Per cell: trees selected (reachable at the selection), feasible (selected trees the
mission's planner did not prove infeasible before any driving: no approach pose, or no
pose connected to the start at all), grabbed (the mission's jaw sensor judged the grab good
AND the simulator's ground truth has the target's stem between the jaws: a grab on another
stem or on none does not count), grabbed within 0.1 m of the TRUE stem axis
(the simulator's true base pose and joint readings when the gripper closed), the mission's
computing per tree (planning, detection, control: target <= 1 s; in CPU time of the
process, which a loaded machine inflates far less than the wall time but still raises through
the cores' shared caches, so that runs compare on one load; and in wall time) and the machine time per
tree (simulated). A seed whose start or selection finds nothing says why (no_start /
no_targets) and counts no trees; a seed whose start the simulated machine refuses (a trunk
the map missed blocks it: start_refused) says why and counts its selected trees as not
grabbed.

``--stand-model standgen`` runs the mission on stands of the independent stand model
(sylva.standgen, docs/stand_models.md) instead: per seed a standgen stand of --size at each
density (trees per m^2, standgen's trees_per_ha / 1e4; default its own 830 per ha), written
as ``sylva sim standgen`` writes it and taken as ``sylva demo --stand`` takes it
(demo_mission.prepare_stand: the maps and trees from its cloud.las, the simulator's world
from its stems.csv, ground_truth.json and terrain.asc); layout "standgen" in the cells (an
explicit --layouts is refused with it: standgen's stands have their own layout).
"""

import os
import tempfile
import time
import traceback

import numpy as np

from . import emit_result


# "scans": ICP of the sensor module's scans in the mapping cloud; "machine": the simulator's pose.
LOCALIZATION_SOURCES = ("scans", "machine")
LAYOUTS = ("alley", "unstructured", "uniform")
#: Stand models: sylva::sim's generated worlds, or sylva.standgen's stands (its own layout).
STAND_MODELS = ("sim", "standgen")
#: standgen's own density (StandConfig.trees_per_ha 830 / 1e4), the default of its matrix.
STANDGEN_DENSITY = 0.083
DENSITIES = (0.05, 0.1, 0.14, 0.2, 0.3)
#: Targets of the matrix: shares over the feasible selected trees in every cell up to this density.
TARGET_SHARE = 0.95
TARGET_MAX_DENSITY = 0.2
TARGET_COMPUTE_PER_TREE_S = 1.0
#: Seed statuses of a seed without a mission run (the row's "why" says why).
WITHOUT_MISSION = ("no_start", "no_targets", "no_map", "start_refused", "error")


def run_seed(seed, density=0.14, resolution_m=0.1, trees=5, size_m=40.0, clutter="medium", out_dir=None,
             localization="scans", layout="alley", operator_offset=(0.0, 0.0, 0.0)):
    """One seed's mission; returns the per-tree rows and the seed's totals. `operator_offset`
    (dx, dy, dyaw): how far the operator's start pose given to the localization is off."""
    from .. import demo_mission as dm
    from ..mapping_job import load_pipeline_config

    if localization not in LOCALIZATION_SOURCES:
        raise ValueError("localization must be one of {} (got {!r})".format(", ".join(LOCALIZATION_SOURCES),
                                                                           localization))
    if layout not in LAYOUTS:
        raise ValueError("layout must be one of {} (got {!r})".format(", ".join(LAYOUTS), layout))

    t0 = time.monotonic()
    row = {"seed": seed, "layout": layout, "density": density, "selected": 0, "grabbed": 0, "trees": []}
    world = dm.make_world(seed, density, layout, size_m, clutter)
    map_config = load_pipeline_config(None, resolution_m)
    result, run = dm.map_world(world, seed=seed, config=map_config)
    detections, detection_setup = dm.profile_and_detect_trees(run.cloud)
    row["detection"] = dict(detection_setup, trees=len(detections))
    dm.add_detected_stems(result.map, detections)
    prior_map = (lambda: dm.localization_map(run.cloud)) if localization == "scans" else None
    return _selection_and_mission(row, world, result.map, map_config.traversability, detections, seed, trees,
                                  out_dir, "{}_{}_seed{}".format(layout, density, seed), operator_offset, prior_map,
                                  t0)


def run_standgen_seed(seed, density=STANDGEN_DENSITY, resolution_m=0.1, trees=5, size_m=40.0, out_dir=None,
                      localization="scans", operator_offset=(0.0, 0.0, 0.0)):
    """One seed's mission on a sylva.standgen stand (`size_m` square, `density` trees per m^2,
    the rest standgen's defaults), as ``sylva demo --stand`` runs it; the row as run_seed's
    (layout "standgen"), plus why a stand without a usable map has no mission."""
    from .. import demo_mission as dm
    from .. import standgen

    if localization not in LOCALIZATION_SOURCES:
        raise ValueError("localization must be one of {} (got {!r})".format(", ".join(LOCALIZATION_SOURCES),
                                                                           localization))
    t0 = time.monotonic()
    row = {"seed": seed, "layout": "standgen", "density": density, "selected": 0, "grabbed": 0, "trees": []}
    out = os.path.join(out_dir or tempfile.mkdtemp(prefix="sylva_eval_mission_"),
                       "standgen_{}_seed{}".format(density, seed))
    standgen.generate(standgen.StandConfig(seed=int(seed), size_x_m=float(size_m), size_y_m=float(size_m),
                                           trees_per_ha=float(density) * 1e4)).write(os.path.join(out, "stand"))
    stand = dm.prepare_stand(os.path.join(out, "stand"), resolution_m)
    row["stems"] = len(stand.stems)
    if stand.unusable:
        row.update(status="no_map", why=stand.unusable, wall_s=time.monotonic() - t0)
        return row
    detections = stand.detect()
    row["detection"] = dict(stand.detection_setup, trees=len(detections))
    return _selection_and_mission(row, stand.world, stand.grid, stand.profiled.setup.config.traversability,
                                  detections, seed, trees, out, "mission", operator_offset,
                                  stand.prior_map if localization == "scans" else None, t0)


def _selection_and_mission(row, world, grid, traversability, detections, seed, trees, out_dir, name, operator_offset,
                           prior_map, t0):
    """A seed's start, selection and mission on a prepared world and map (the detections in
    its planning layers; `traversability` the parameters the map was made with, which the
    planning layers take as ``sylva demo`` does), the mission's log in `out_dir`/`name`
    (`out_dir` None: a temporary folder); `prior_map` makes the localization's prior map, or
    is None."""
    from .. import demo_mission as dm

    cfg = dm.mission_config(seed=seed, traversability=traversability)
    planner = dm.harvest_planner(grid, cfg)
    found, targets, selection = dm.choose_start_and_select(world, grid, detections, count=trees, planner=planner)
    if not found["found"]:
        row.update(status="no_start", why=found["check"]["detail"], wall_s=time.monotonic() - t0)
        return row
    start = (found["pose"].x, found["pose"].y, found["pose"].yaw_rad)
    row.update(selected=len(targets), selection=selection["message"], start=list(start),
               start_from_stand_edge=found["from_stand_edge"])
    if not targets:
        row.update(status="no_targets", why=selection["message"], wall_s=time.monotonic() - t0)
        return row
    out = out_dir or tempfile.mkdtemp(prefix="sylva_eval_mission_")
    tilt = TiltRecorder()
    try:
        res = dm.run_mission(world, grid, targets, os.path.join(out, name), seed=seed, config=cfg,
                             say_fn=lambda msg: None, start=start, operator_offset=operator_offset,
                             prior_map=prior_map() if prior_map is not None else None, on_cycle=tilt)
    except dm.StartRefused as refused:
        # The selected trees count as not grabbed: the map called the start free, the world blocks it.
        row.update(status="start_refused", why=str(refused), wall_s=time.monotonic() - t0)
        _tree_rows(row, dm.not_started_trees(targets, str(refused)))
        return row
    _mission_figures(row, dm.summarize(res, targets), res, t0)
    for t in row["trees"]:
        t.update(tilt.tree_figures(t["id"]))
    row["tilt_error_max_rad"] = list(tilt.max_error_rad)  # over the run, [roll, pitch]
    return row


class TiltRecorder:
    """run_mission's on_cycle hook: the base tilt the mission sees (the state estimator's roll
    and pitch: the IMU's plus its low-passed offset towards the localization fixes' tilt) against
    the simulator's true pose, when a grab is planned (grab_tree started: the arm planner's
    tipping margin and its stem clearance rest on that tilt) and when the jaws have closed
    (grab_tree succeeded). Per tree the last grab's: {"plan": ..., "grasp": ...}, each with the
    estimated and true roll and pitch (rad) and the machine time. Over the whole run, every
    `every` cycles: the largest errors of the estimated roll and pitch, absolute (max_error_rad)."""

    def __init__(self, every=20):
        self.by_tree = {}
        self.max_error_rad = [0.0, 0.0]
        self._every = int(every)
        self._cycles = 0
        self._subscribed = False

    def __call__(self, hm, simm, machine):
        if not self._subscribed:
            self._subscribed = True
            hm.subscribe(lambda e: self._on_event(e, simm, machine))
        self._cycles += 1
        if self._cycles % self._every == 0:
            est, true_rpy = machine.estimate["rpy"], simm.true_pose().rpy()
            for i in (0, 1):
                self.max_error_rad[i] = max(self.max_error_rad[i], abs(_angle(float(est[i]) - float(true_rpy[i]))))
        return False  # never interrupts the run

    def _on_event(self, e, simm, machine):
        if e.task != "grab_tree" or e.event not in ("started", "succeeded"):
            return
        est = machine.estimate
        true_rpy = simm.true_pose().rpy()
        sample = {"time_s": float(est["time_s"]), "estimated_roll_rad": float(est["rpy"][0]),
                  "estimated_pitch_rad": float(est["rpy"][1]), "true_roll_rad": float(true_rpy[0]),
                  "true_pitch_rad": float(true_rpy[1]),
                  # What the chassis stands on: a held chassis on uneven ground rests on three wheels
                  # and rocks onto another three as the arm moves its centre of mass.
                  "wheel_loads_n": [float(l["contact_force_n"]) for l in simm.state()["legs"]]}
        rec = self.by_tree.setdefault(e.tree, {})
        if e.event == "started":
            rec.clear()  # a retried grab: the plan that the grasp follows
            rec["plan"] = sample
        else:
            rec["grasp"] = sample

    def tree_figures(self, tree_id):
        """The tree row's fields: tilt_error_at_plan_rad / tilt_error_at_grasp_rad ([roll, pitch],
        estimated - true; None without that moment) and the estimated and true tilt change from
        the plan to the grasp (tilt_change_estimated_rad / tilt_change_true_rad, [roll, pitch])."""
        rec = self.by_tree.get(tree_id, {})
        err = lambda s: None if s is None else [_angle(s["estimated_roll_rad"] - s["true_roll_rad"]),  # noqa: E731
                                                _angle(s["estimated_pitch_rad"] - s["true_pitch_rad"])]
        plan, grasp = rec.get("plan"), rec.get("grasp")
        out = {"tilt_error_at_plan_rad": err(plan), "tilt_error_at_grasp_rad": err(grasp),
               "tilt_change_estimated_rad": None, "tilt_change_true_rad": None,
               "wheel_loads_at_plan_n": None if plan is None else plan["wheel_loads_n"],
               "wheel_loads_at_grasp_n": None if grasp is None else grasp["wheel_loads_n"]}
        if plan is not None and grasp is not None:
            out["tilt_change_estimated_rad"] = [_angle(grasp["estimated_roll_rad"] - plan["estimated_roll_rad"]),
                                                _angle(grasp["estimated_pitch_rad"] - plan["estimated_pitch_rad"])]
            out["tilt_change_true_rad"] = [_angle(grasp["true_roll_rad"] - plan["true_roll_rad"]),
                                           _angle(grasp["true_pitch_rad"] - plan["true_pitch_rad"])]
        return out


def _angle(a):
    # An angle difference wrapped to [-pi, pi).
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def _tilt_errors(trees, key, axis):
    # |estimated - true| of one tilt axis (0 roll, 1 pitch) at one moment over the trees that have it.
    return [abs(t[key][axis]) for t in trees if t.get(key) is not None]


def _mission_figures(row, s, res, t0):
    # The seed row's figures of a mission summary `s` (summarize) and its result `res`.
    # Grabbed: the mission's jaw sensor says so AND the jaws hold the target's stem (ground truth).
    row.update(grabbed=s["trees_grabbed"] - s["trees_grabbed_not_holding_target"],
               grabbed_not_holding_target=s["trees_grabbed_not_holding_target"],
               grabbed_blind=s["trees_grabbed_blind"], status=s["mission_status"],
               mission_failure=s["mission_failure"],
               machine_time_s=res["machine_time_s"], mission_wall_s=res["wall_time_s"], wall_s=time.monotonic() - t0,
               localization=res["localization"], trunk_contacts=s["trunk_contacts"])
    _tree_rows(row, s["trees"])


def _tree_rows(row, trees):
    # The seed row's per-tree figures of summarize()'s tree rows `trees`.
    for t in trees:
        row["trees"].append({k: t.get(k) for k in (
            "id", "status", "reason", "detail", "machine_time_s", "compute_time_s", "compute_cpu_s", "machine_step_time_s",
            "sensor_time_s", "compute_by_task_s", "true_axis_error_m", "grasp_error_m", "detected", "holds_target",
            "held_tree_ids", "jaw_width_m")})


def _stats(values):
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return None
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "max": float(v.max())}


def _is_infeasible(t):
    """The mission's planner proved there is nothing to drive to (every approach pose of the
    map rejected, or no approach pose connected to the start at all), before any driving."""
    d = t["detail"] or ""
    return t["status"] == "skipped" and t["reason"] == "no_plan" and (
        d.startswith("no_approach_pose") or "not even the footprint's inscribed disc" in d)


def _holds_target(t):
    # The mission grabbed the tree and the jaws hold its stem (None: nothing to compare with).
    return t["status"] in ("grabbed", "grabbed_blind") and t.get("holds_target") is not False


def figures(rows):
    """The figures over a set of seed rows (one cell, or everything)."""
    per_tree = [t for r in rows for t in r["trees"]]
    # A grab counts when the jaws hold the target's stem (the simulator's ground truth scores
    # it; holds_target None: no true tree to compare, the mission's word stands).
    grabbed = [t for t in per_tree if _holds_target(t)]
    worked = [t for t in per_tree if t["status"] != "pending" and (t["machine_time_s"] or 0.0) > 0.0]
    selected = sum(r["selected"] for r in rows)
    within = [t for t in grabbed if t["true_axis_error_m"] is not None and t["true_axis_error_m"] < 0.1]
    infeasible = [t for t in per_tree if _is_infeasible(t)]
    feasible = selected - len(infeasible)
    by_task = {}
    for t in worked:
        for k, v in (t["compute_by_task_s"] or {}).items():
            by_task.setdefault(k, []).append(v)
    reasons = {}
    for t in per_tree:
        if t["status"] in ("grabbed", "grabbed_blind") and not _holds_target(t):
            key = "{}: the jaws hold {}, not the target".format(
                t["status"], "true tree(s) {}".format(t["held_tree_ids"]) if t.get("held_tree_ids") else "no stem")
            reasons[key] = reasons.get(key, 0) + 1
        elif t["status"] not in ("grabbed", "grabbed_blind"):
            key = "{}: {}".format(t["status"], t["reason"] or "no reason recorded")
            if t["reason"] == "mission_failed":  # the mission's failure is the pending tree's reason
                key += " ({})".format(t["detail"])
            reasons[key] = reasons.get(key, 0) + 1
    for r in rows:
        if r.get("status") in WITHOUT_MISSION:
            key = "seed {}: {}".format(r["seed"], r["status"])
            reasons[key] = r.get("why", "")
    share = lambda a, b: a / b if b else None  # noqa: E731
    # Seeds whose mission ran; a row of an older run without the record leaves the count unknown.
    ran = [r for r in rows if r.get("status") not in WITHOUT_MISSION]
    touches = None if not ran or any(r.get("trunk_contacts") is None for r in ran) else \
        [c for r in ran for c in r["trunk_contacts"]]
    return {
        "seeds_run": len(rows),
        "seeds_without_mission": [r["seed"] for r in rows
                                  if r.get("status") in WITHOUT_MISSION],
        "trees_selected": selected, "trees_feasible": feasible, "trees_infeasible": len(infeasible),
        "trees_grabbed": len(grabbed), "grabbed_blind": sum(t["status"] == "grabbed_blind" for t in grabbed),
        "grabbed_not_holding_target": sum(t["status"] in ("grabbed", "grabbed_blind") and not _holds_target(t)
                                          for t in per_tree),
        "trees_within_0_1m": len(within),
        "grabbed_share": share(len(grabbed), selected),
        "grabbed_share_of_feasible": share(len(grabbed), feasible),
        "within_0_1m_share_of_grabbed": share(len(within), len(grabbed)),
        "within_0_1m_share_of_feasible": share(len(within), feasible),
        "not_grabbed": reasons,
        "true_axis_error_m": _stats([t["true_axis_error_m"] for t in grabbed]),
        "machine_time_per_tree_s": _stats([t["machine_time_s"] for t in worked]),
        "compute_time_per_tree_s": _stats([t["compute_time_s"] for t in worked]),
        "compute_cpu_per_tree_s": _stats([t.get("compute_cpu_s") for t in worked]),
        "compute_time_per_tree_by_task_s": {k: float(np.mean(v)) for k, v in sorted(by_task.items())},
        "machine_step_time_per_tree_s": _stats([t["machine_step_time_s"] for t in worked]),
        "sensor_time_per_tree_s": _stats([t["sensor_time_s"] for t in worked]),
        # The machine touching a trunk (simulator's ground truth, any body but the jaws).
        "trunk_touches": None if touches is None else len(touches),
        "trunk_touch_peak_force_n": None if not touches else max(c["peak_force_n"] for c in touches),
        "trunk_touches_by_part": None if touches is None else
        {p: sum(c["part"] == p for c in touches) for p in sorted({c["part"] for c in touches})},
        # The estimated base tilt against the simulator's true one (|estimated - true|, rad), at
        # the grasp of the grabbed trees and at the plan of every planned grab (a run recorded
        # before the figure existed has none).
        "tilt_error_at_grasp_rad": {"roll": _stats(_tilt_errors(grabbed, "tilt_error_at_grasp_rad", 0)),
                                    "pitch": _stats(_tilt_errors(grabbed, "tilt_error_at_grasp_rad", 1))},
        "tilt_error_at_plan_rad": {"roll": _stats(_tilt_errors(per_tree, "tilt_error_at_plan_rad", 0)),
                                   "pitch": _stats(_tilt_errors(per_tree, "tilt_error_at_plan_rad", 1))},
        # ... and the largest over the missions' whole runs (sampled), [roll, pitch].
        "tilt_error_max_over_runs_rad": None if not any(r.get("tilt_error_max_rad") for r in ran) else
        [max(r["tilt_error_max_rad"][i] for r in ran if r.get("tilt_error_max_rad")) for i in (0, 1)],
    }


def _meets(cell, density):
    """The cell against the matrix targets (None where it has no figure to judge)."""
    # On CPU time: the wall time of a shared machine grows with its load.
    c = cell["compute_cpu_per_tree_s"]
    out = {"compute_cpu_per_tree_max_s_le_1": None if c is None else c["max"] <= TARGET_COMPUTE_PER_TREE_S}
    if density <= TARGET_MAX_DENSITY + 1e-9:
        g, w = cell["grabbed_share_of_feasible"], cell["within_0_1m_share_of_grabbed"]
        out["grabbed_share_of_feasible_ge_0_95"] = None if g is None else g >= TARGET_SHARE
        out["within_0_1m_share_of_grabbed_ge_0_95"] = None if w is None else w >= TARGET_SHARE
    return out


def _run_cell_seed(task):
    """run_seed for one (layout, density, seed) of the matrix; a crash is recorded as the
    seed's result (status "error" with the traceback), not the end of the eval."""
    layout, dens, seed, kw = task
    try:
        if layout == "standgen":
            return run_standgen_seed(seed, dens, **kw)
        return run_seed(seed, dens, layout=layout, **kw)
    except Exception as exc:
        return {"seed": seed, "layout": layout, "density": dens, "selected": 0, "grabbed": 0, "trees": [],
                "status": "error", "why": "{}: {}".format(type(exc).__name__, exc),
                "traceback": traceback.format_exc(), "wall_s": 0.0}


def evaluate(seeds, density=0.14, resolution_m=0.1, trees=5, out_dir=None, progress=None, localization="scans",
             layouts=("alley",), densities=None, size_m=40.0, jobs=1):
    """The matrix layouts x densities (default: the one `density`) x seeds, `jobs` seeds at a
    time (separate processes: each mission is single-threaded apart from its planning)."""
    densities = list(densities) if densities else [density]
    kw = dict(resolution_m=resolution_m, trees=trees, size_m=size_m, out_dir=out_dir, localization=localization)
    tasks = [(layout, dens, seed, kw) for layout in layouts for dens in densities for seed in seeds]

    def report(r):
        if progress:
            progress("{} {} seed {}: {} of {} grabbed{} ({:.0f} s wall)".format(
                r["layout"], r["density"], r["seed"], r["grabbed"], r["selected"],
                "" if r.get("status") not in WITHOUT_MISSION else
                ", " + r["status"] + ": " + r.get("why", ""), r.get("wall_s", 0.0)))

    rows = []
    if jobs > 1:
        import concurrent.futures
        import multiprocessing

        # "spawn": the parent's TBB and MuJoCo threads must not be forked.
        with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            for r in pool.map(_run_cell_seed, tasks):
                report(r)
                rows.append(r)
    else:
        for task in tasks:
            rows.append(_run_cell_seed(task))
            report(rows[-1])
    return matrix_result(rows, layouts, densities, seeds, resolution_m, trees, size_m, localization)


def matrix_result(rows, layouts, densities, seeds, resolution_m, trees, size_m, localization):
    """The matrix's figures from its seed rows: per cell (layout x density) and over all."""
    cells = []
    for layout in layouts:
        for dens in densities:
            cell_rows = [r for r in rows if r["layout"] == layout and r["density"] == dens]
            if not cell_rows:
                continue
            cell = dict(layout=layout, density_trees_per_m2=dens, **figures(cell_rows))
            cell["meets_targets"] = _meets(cell, dens)
            cells.append(cell)
    return {
        "what": "sylva eval mission: the demo's mission over stand layouts x densities x seeds (MuJoCo machine)",
        "layouts": list(layouts), "densities_trees_per_m2": list(densities), "seeds": list(seeds),
        "resolution_m": resolution_m, "trees_per_seed": trees, "size_m": size_m,
        "targets": {"grabbed_share_of_feasible": TARGET_SHARE, "within_0_1m_share_of_grabbed": TARGET_SHARE,
                    "up_to_density_trees_per_m2": TARGET_MAX_DENSITY,
                    "compute_cpu_per_tree_max_s": TARGET_COMPUTE_PER_TREE_S},
        "cells": cells,
        "all": figures(rows),
        "localization": _localization_figures(rows, localization),
        "per_seed": rows,
    }


def combine(results):
    """One matrix from runs of parts of it (e.g. one JSON per cell or seed, run apart so that
    finished parts survive an interrupted matrix): their seed rows pooled. The runs must
    share the stand size, map resolution, trees per seed and localization source."""
    if not results:
        raise ValueError("--combine: no results given")
    keys = ("resolution_m", "trees_per_seed", "size_m")
    first = results[0]
    sources = {r["localization"]["source"] for r in results}
    for r in results[1:]:
        for k in keys:
            if r.get(k) != first.get(k):
                raise ValueError("--combine: the runs differ in {} ({} vs {})".format(k, first.get(k), r.get(k)))
    if len(sources) != 1:
        raise ValueError("--combine: the runs differ in the localization source ({})".format(", ".join(sorted(sources))))
    seen, rows = set(), []
    for r in results:
        for row in r["per_seed"]:
            key = (row["layout"], row["density"], row["seed"])
            if key in seen:
                raise ValueError("--combine: {} density {} seed {} is in more than one run".format(*key))
            seen.add(key)
            rows.append(row)
    present = lambda order, values: [v for v in order if v in values] + sorted(set(values) - set(order))  # noqa: E731
    layouts = present(LAYOUTS + ("standgen",), {r["layout"] for r in rows})
    densities = present(DENSITIES, {r["density"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    localization = "scans" if sources == {"scan_to_map_icp"} else "machine"
    return matrix_result(rows, layouts, densities, seeds, first["resolution_m"], first["trees_per_seed"],
                         first["size_m"], localization)


#: The CI form: per layout one reduced stand at a density where it has a mission (the
#: paper's test-site 0.14; the uniform stand, which has no alley or clearing, at 0.05: at
#: 0.14 a 6.2 x 2.4 m machine finds no free spot in it).
QUICK_DENSITY = {"alley": 0.14, "unstructured": 0.14, "uniform": 0.05}
QUICK = {"size_m": 30.0, "trees": 2, "resolution_m": 0.2}


def evaluate_quick(layouts=LAYOUTS, seed=1, out_dir=None, progress=None, localization="scans"):
    """One 30 m stand per layout (QUICK_DENSITY), 2 trees, 0.2 m maps: the matrix's CI form."""
    rows, cells = [], []
    for layout in layouts:
        r = evaluate([seed], resolution_m=QUICK["resolution_m"], trees=QUICK["trees"], out_dir=out_dir,
                     progress=progress, localization=localization, layouts=[layout],
                     densities=[QUICK_DENSITY[layout]], size_m=QUICK["size_m"])
        rows += r["per_seed"]
        cells += r["cells"]
    return {"what": "sylva eval mission --quick: one reduced stand per layout", "layouts": list(layouts),
            "densities_trees_per_m2": [QUICK_DENSITY[l] for l in layouts], "seeds": [seed],
            "resolution_m": QUICK["resolution_m"], "trees_per_seed": QUICK["trees"], "size_m": QUICK["size_m"],
            "cells": cells, "all": figures(rows), "localization": _localization_figures(rows, localization),
            "per_seed": rows}


#: The CI form on standgen: one stand of the demo's size at standgen's own density, 2 trees,
#: 0.2 m maps (about 25 s of CPU). Not a smaller stand: on a 24 m one the scan localization
#: was lost turning 6 m from the stand's edge (seed 1; docs/mission_demo.md).
QUICK_STANDGEN = {"size_m": 40.0, "trees": 2, "resolution_m": 0.2}


def evaluate_quick_standgen(seed=1, out_dir=None, progress=None, localization="scans"):
    """One 40 m standgen stand at its own density (QUICK_STANDGEN): the standgen matrix's CI form."""
    q = QUICK_STANDGEN
    return evaluate([seed], resolution_m=q["resolution_m"], trees=q["trees"], out_dir=out_dir, progress=progress,
                    localization=localization, layouts=["standgen"], densities=[STANDGEN_DENSITY], size_m=q["size_m"])


def _localization_figures(rows, localization):
    """The localization over the seeds: source, estimate-vs-truth error over all trajectory
    samples (worst seed's mean and max), ICP scans, fixes (partial ones among them) and CPU per machine minute, and the
    re-localizations at the start."""
    locs = [r["localization"] for r in rows if r.get("localization")]
    out = {"source": "scan_to_map_icp" if localization == "scans" else "machine_pose"}
    errs = [l["error_m"] for l in locs if l.get("error_m")]
    if errs:
        out["error_m_mean_worst_seed"] = max(e["mean"] for e in errs)
        out["error_m_mean_over_seeds"] = float(np.mean([e["mean"] for e in errs]))
        out["error_m_max"] = max(e["max"] for e in errs)
    icp = [l["icp"] for l in locs if l.get("icp")]
    if icp:
        machine_s = sum(r.get("machine_time_s", 0.0) for r in rows if (r.get("localization") or {}).get("icp"))
        out["scans"] = sum(i["scans"] for i in icp)
        out["fixes_accepted"] = sum(i["fixes_accepted"] for i in icp)
        out["fixes_rejected"] = sum(i["fixes_rejected"] for i in icp)
        out["icp_not_ok"] = sum(i["icp_not_ok"] for i in icp)
        # Accepted fixes of a registration unconstrained along one direction only (the fix
        # measures the others); a run recorded before they were counted has none.
        out["partial_fixes"] = sum(i.get("partial_fixes", 0) for i in icp)
        out["icp_cpu_ms_per_scan"] = 1000.0 * sum(i["cpu_s"] for i in icp) / max(1, out["scans"])
        out["icp_cpu_s_per_machine_minute"] = 60.0 * sum(i["cpu_s"] for i in icp) / machine_s if machine_s else None
        starts = [i["start"] for i in icp if i.get("start")]
        out["start_relocalized"] = sum(bool(s["localized"]) for s in starts)
        out["start_relocalization_failed"] = sum(bool(s["failed"]) for s in starts)
    return out


def _pct(v):
    return "-" if v is None else "{:.0%}".format(v)


def _fmt(s, key="mean", digits=2):
    return "-" if not s else "{:.{}f}".format(s[key], digits)


def _touches(c):
    # "-": not recorded by the runs pooled here; else the count, the parts and the peak force.
    n = c.get("trunk_touches")
    if n is None:
        return "-"
    if n == 0:
        return "0"
    return "{} ({}; peak {:.1f} kN)".format(n, ", ".join("{} x{}".format(p, k) for p, k in c["trunk_touches_by_part"].items()),
                                           1e-3 * c["trunk_touch_peak_force_n"])


def _tilt(c):
    # The estimated base tilt's error at the grasp: roll / pitch p95 (max); "-" where no run recorded it.
    t = c.get("tilt_error_at_grasp_rad") or {}
    if not t.get("roll") or not t.get("pitch"):
        return "-"
    # 4 digits: the simulator's errors are tenths of a milliradian.
    return "{} ({}) / {} ({})".format(_fmt(t["roll"], "p95", 4), _fmt(t["roll"], "max", 4), _fmt(t["pitch"], "p95", 4),
                                      _fmt(t["pitch"], "max", 4))


def _markdown(r):
    lines = ["Mission over {} x {} x {} seeds ({} m stands, {} m maps, {} trees per seed)".format(
        "/".join(r["layouts"]), "/".join(str(d) for d in r["densities_trees_per_m2"]), len(r["seeds"]), r["size_m"],
        r["resolution_m"], r["trees_per_seed"]), "",
        "| layout | density | selected | feasible | grabbed | within 0.1 m | grabbed / feasible | within / grabbed | "
        "computing per tree, CPU mean / max [s] | wall mean / max [s] | machine time per tree [s] | trunk touches | "
        "tilt error at the grasp, roll / pitch p95 (max) [rad] | not grabbed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in r["cells"]:
        lines.append("| {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} / {} | {} | {} | {} | {} |".format(
            c["layout"], c["density_trees_per_m2"], c["trees_selected"], c["trees_feasible"], c["trees_grabbed"],
            c["trees_within_0_1m"], _pct(c["grabbed_share_of_feasible"]), _pct(c["within_0_1m_share_of_grabbed"]),
            _fmt(c["compute_cpu_per_tree_s"]), _fmt(c["compute_cpu_per_tree_s"], "max"),
            _fmt(c["compute_time_per_tree_s"]), _fmt(c["compute_time_per_tree_s"], "max"),
            _fmt(c["machine_time_per_tree_s"], digits=0), _touches(c), _tilt(c),
            "; ".join("{} x{}".format(k, v) if isinstance(v, int) else "{} ({})".format(k, v)
                      for k, v in c["not_grabbed"].items()) or "-"))
    a = r["all"]
    lines += ["", "All cells: {} selected, {} feasible, {} grabbed ({}), {} within 0.1 m ({} of grabbed); true-axis "
              "error mean {} / p95 {} / max {} m; computing per tree CPU mean {} / max {} s, wall mean {} / max {} s; "
              "the machine touched a trunk: {}"
              .format(
                  a["trees_selected"], a["trees_feasible"], a["trees_grabbed"], _pct(a["grabbed_share_of_feasible"]),
                  a["trees_within_0_1m"], _pct(a["within_0_1m_share_of_grabbed"]), _fmt(a["true_axis_error_m"], digits=3),
                  _fmt(a["true_axis_error_m"], "p95", 3), _fmt(a["true_axis_error_m"], "max", 3),
                  _fmt(a["compute_cpu_per_tree_s"]), _fmt(a["compute_cpu_per_tree_s"], "max"),
                  _fmt(a["compute_time_per_tree_s"]), _fmt(a["compute_time_per_tree_s"], "max"), _touches(a)),
              "Localization: " + ", ".join("{} {}".format(k, "{:.4g}".format(v) if isinstance(v, float) else v)
                                           for k, v in r["localization"].items())]
    return "\n".join(lines) + "\n"


def _csv(text, cast, what):
    try:
        values = [cast(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError("{} must be a comma-separated list (got {!r})".format(what, text))
    if not values:
        raise ValueError("{} must not be empty".format(what))
    return values


def _run(args):
    import sys

    if args.seeds < 1:
        raise ValueError("--seeds must be >= 1, got {}".format(args.seeds))
    if args.jobs < 1:
        raise ValueError("--jobs must be >= 1, got {}".format(args.jobs))
    if args.resolution <= 0.0:
        raise ValueError("--resolution must be > 0, got {}".format(args.resolution))
    if args.stand_model == "standgen" and args.layouts is not None:
        raise ValueError("--layouts {} with --stand-model standgen: standgen's stands have their own layout (clumps, "
                         "gaps and a skid trail), --layouts chooses sylva::sim's; drop --layouts or use "
                         "--stand-model sim".format(args.layouts))
    layouts = _csv(args.layouts if args.layouts is not None else ",".join(LAYOUTS), str, "--layouts")
    for l in layouts:
        if l not in LAYOUTS:
            raise ValueError("--layouts: unknown layout {!r} (one of {})".format(l, ", ".join(LAYOUTS)))
    if args.stand_model == "standgen":
        layouts = ["standgen"]  # standgen's own layout: clumps, gaps and a skid trail
        if args.densities is None:
            args.densities = str(STANDGEN_DENSITY)
    densities = _csv(args.densities or ",".join(str(d) for d in DENSITIES), float, "--densities")
    if any(not (0.0 < d <= 0.5) for d in densities):
        raise ValueError("--densities must lie in (0, 0.5] trees/m^2 (got {})".format(args.densities))
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    progress = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    if args.combine:
        import json

        results = []
        for path in args.combine:
            try:
                with open(path) as f:
                    results.append(json.load(f))
            except (OSError, ValueError) as exc:
                raise type(exc)("--combine {}: {}".format(path, exc))
            if not isinstance(results[-1], dict) or "per_seed" not in results[-1]:
                raise ValueError("--combine {}: not the JSON of sylva eval mission (no per_seed rows)".format(path))
        result = combine(results)
    elif args.quick and args.stand_model == "standgen":
        result = evaluate_quick_standgen(args.first_seed, out_dir=args.out, progress=progress,
                                         localization=args.localization)
    elif args.quick:
        result = evaluate_quick(layouts, args.first_seed, out_dir=args.out, progress=progress,
                                localization=args.localization)
    else:
        result = evaluate(seeds, resolution_m=args.resolution, trees=args.trees, out_dir=args.out, progress=progress,
                          localization=args.localization, layouts=layouts, densities=densities, size_m=args.size,
                          jobs=args.jobs)
    return emit_result(result, args.json, _markdown(result))


def register(eval_subparsers):
    """Adds ``sylva eval mission`` to the evaluation sub-verbs (`eval_subparsers`)."""
    p = eval_subparsers.add_parser("mission", help="the whole simulated mission over stand layouts x densities x seeds: "
                                                   "trees selected, feasible, grabbed, within 0.1 m, times per tree",
                                   description=__doc__)
    p.add_argument("--layouts", help="comma-separated stand layouts of --stand-model sim (default: all three); "
                                     "refused with --stand-model standgen, whose stands have their own layout")
    p.add_argument("--densities",
                   help="comma-separated trees per m^2 (default: the paper's planning range 0.05-0.3; with "
                        "--stand-model standgen its own {})".format(STANDGEN_DENSITY))
    p.add_argument("--stand-model", choices=list(STAND_MODELS), default="sim",
                   help="sim: sylva::sim's generated stands (--layouts); standgen: stands of the independent model "
                        "sylva.standgen, taken as `sylva demo --stand` takes them, in their own layout (no --layouts)")
    p.add_argument("--seeds", type=int, default=3, help="seeds per cell")
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--size", type=float, default=40.0, help="stand size in metres (the demo's 40)")
    p.add_argument("--resolution", type=float, default=0.1, help="map cell size in metres (the default demo's 0.1)")
    p.add_argument("--trees", type=int, default=5, help="trees selected per seed")
    p.add_argument("--out", help="folder for the per-seed mission logs (default: a temporary folder)")
    p.add_argument("--jobs", type=int, default=1, help="seeds run at the same time (processes)")
    p.add_argument("--json", help="write the figures as JSON (plus the .md table beside it)")
    p.add_argument("--quick", action="store_true",
                   help="one 30 m stand per layout (alley and unstructured at 0.14, uniform at 0.05 trees/m^2), "
                        "2 trees, 0.2 m maps (the CI form)")
    p.add_argument("--combine", nargs="+", metavar="JSON",
                   help="run nothing: pool the seed rows of earlier runs' JSON (parts of the matrix) into one "
                        "matrix and report it as a run would")
    p.add_argument("--localization", choices=list(LOCALIZATION_SOURCES), default="scans",
                   help="scans: ICP of the sensor module's scans in the mapping cloud (the demo's default); "
                        "machine: the simulator's pose as the fix")
    p.set_defaults(func=_run)
