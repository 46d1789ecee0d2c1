"""``sylva plan``: approach pose and path to a tree on a map (paper Algorithms 1 and 2).

Plans as the harvesting mission plans (sylva.planning.HarvestPlanner): the map's planning
layers are built first (sylva.planning.add_planning_layers: stems from the map's stem
layer, plus --stems from a stand detection, in the drive layer and the arm layer), the arm
slab is tested on the arm layer up to the edge of the target's own trunk, the grab
manoeuvre against the map's trunks, with the mission's planner (hybrid A*, the paper's 5 s,
approach distances 4.5-5.6 m). The start pose is checked first (footprint free, a path out);
with --search-start, a start that is not valid or reaches none of the targets is replaced by
the one the mission's start search finds (sylva.mission.find_start_and_targets: the valid start
nearest it, then those near the map's edges and corners), and the JSON's start_search says
what was tried.

Coordinates: --start, --tree and the tree list of --trees are in the cloud's own (source)
coordinates, those of every other verb's output (`sylva detect`'s tree list, `sylva sim
world`'s ground truth, a georeferenced scan's easting and northing). The map frame the
planner works in is that minus the map's geo_origin; the conversion is done by
sylva.planning.source_to_map, and the JSON's poses and paths are in source coordinates again.

The targets: --tree X,Y (repeatable), or --trees FILE (a tree list CSV / GeoJSON, e.g. from
`sylva detect`): every tree of it, or those named by --tree-id or within --within metres of
the start. A list's trees go through the mission's target selection
(sylva.mission.select_reachable_targets, every tree a candidate): its snags (class snag) are
skipped unless --keep-snags, as the mission skips them, and the JSON's "selection" carries
every tree's verdict (snag, unreachable, selected, ...); the selection's check of a tree from
the start is the full plan with the command's planner, and the command takes it as the tree's
plan for one target or --each instead of planning the tree again. Several targets are one mission
(operator or optimised order); with --each every target is planned on its own from the start
(the approach pose of each tree of a list).

Writes a JSON plan (status, approach pose, path as [x, y, yaw, direction], timings,
lengths, approach-pose counts, the start check) and a PNG of the plan over the drive layer
(in the map frame).
"""
import json
import math
import os
import sys


def _floats(text, n, what):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError("{} must be {} comma-separated numbers (got '{}')".format(what, n, text))
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError("{} must be {} finite comma-separated numbers (got '{}')".format(what, n, text))
    return values


def load_planning_map(path):
    """A GridMap from a `sylva map` output folder (map.sylvamap), a .sylvamap file, or a
    .npz with `occupancy` (cells_y, cells_x), `resolution` and `min_corner`."""
    from sylva import mapping
    import numpy as np

    if os.path.isdir(path):
        native = os.path.join(path, "map.sylvamap")
        if not os.path.exists(native):
            raise OSError("map folder {} has no map.sylvamap (write one with 'sylva map')".format(path))
        return mapping.load_map(native)
    if not os.path.exists(path):
        raise OSError("map {} does not exist".format(path))
    if path.endswith(".npz"):
        data = np.load(path)
        for key in ("occupancy", "resolution", "min_corner"):
            if key not in data:
                raise ValueError("map {} lacks the array '{}' (needs occupancy, resolution, min_corner)".format(path, key))
        occ = np.asarray(data["occupancy"], dtype=np.float32)
        if occ.ndim != 2:
            raise ValueError("map {}: occupancy must be 2-D (cells_y, cells_x), got shape {}".format(path, occ.shape))
        grid = mapping.GridMap(np.asarray(data["min_corner"], dtype=float), float(data["resolution"]),
                               occ.shape[1], occ.shape[0])
        grid.set("occupancy", occ)
        return grid
    return mapping.load_map(path)


def plan_to_dict(plan):
    """A PlanResult as the JSON ``sylva plan`` prints: status, message, approach pose (x, y in
    m, yaw in rad, map frame), the figures (s, m) and Algorithm 1's counts."""
    ap = plan.approach_pose
    a = plan.approach
    return {
        "status": plan.status_name,
        "message": plan.message,
        "approach_pose": [ap.x, ap.y, ap.yaw_rad] if plan.success() else None,
        "path": plan.path_array().tolist() if plan.success() else [],
        "segments": [{"direction": s.direction, "poses": len(s.poses)} for s in plan.path],
        "timings_s": {"t_approach": plan.t_approach_s, "t_init": plan.t_init_s, "t_total": plan.t_total_s,
                      "t_plan": plan.t_plan_s, "t_init_cpu": plan.t_init_cpu_s, "t_plan_cpu": plan.t_plan_cpu_s},
        "lengths_m": {"d_init": plan.d_init_m, "d_final": plan.d_final_m, "d_lb": plan.d_lb_m,
                      "start_escape": plan.start_escape_m},
        "approach_poses": {
            "candidates": a.num_candidates,
            "removed_unreachable": a.removed_unreachable,
            "removed_in_collision": a.removed_in_collision,
            "removed_by_grab_check": a.removed_by_grab_check,
            "removed_by_swing_check": a.removed_by_swing_check,
            "removed_by_heuristics": a.removed_by_heuristics,
            "feasible": len(a.poses),
        },
    }


def planning_config(args):
    """The mission's planning (layers, planner, arm layer, grab check) with the command
    line's overrides."""
    from sylva import planning
    from sylva.demo_mission import mission_config

    cfg = mission_config().harvest_planner()
    if args.config:
        cfg.planner = planning.BasePlannerConfig.load(args.config)
    if args.planner:
        cfg.planner.planner = args.planner
    if args.time_budget is not None:
        cfg.planner.time_budget_s = args.time_budget
    if args.time_budget_clock:
        cfg.planner.time_budget_clock = args.time_budget_clock
    if args.seed is not None:
        cfg.planner.seed = args.seed
    if args.layer:
        cfg.planner.occupancy.layer = args.layer
    cfg.validate()
    return cfg


def known_stems(path, grid):
    """(N, 3) x, y, diameter of a tree list (CSV / GeoJSON in the cloud's source
    coordinates, e.g. `sylva detect`'s), in the map frame; trees without a DBH are left out."""
    import numpy as np
    from sylva import mission, planning

    rows = [list(planning.source_to_map(grid, np.asarray(t.position_m, float))) + [t.dbh_m]
            for t in mission.load_tree_list(path) if math.isfinite(t.dbh_m) and t.dbh_m > 0]
    return np.asarray(rows, float).reshape(-1, 3)


def _source_path(grid, path):
    """A path array [x, y, yaw, direction] of the map frame in source coordinates
    (sylva.planning.map_to_source of every pose)."""
    import numpy as np
    from sylva import planning

    out = np.asarray(path, float).reshape(-1, 4).copy()
    for row in out:
        row[:2] = planning.map_to_source(grid, row[:2])
    return out.tolist()


def _source_plan_dict(grid, plan):
    """plan_to_dict with the approach pose and the path in source coordinates."""
    from sylva import planning

    d = plan_to_dict(plan)
    if plan.success():
        ap = planning.map_to_source(grid, plan.approach_pose)
        d["approach_pose"] = [ap.x, ap.y, ap.yaw_rad]
        d["path"] = _source_path(grid, d["path"])
    return d


def _tree_ids(values):
    return [i.strip() for v in values for i in v.split(",") if i.strip()]


def targets(args, grid, start_xy):
    """The targets of the command line: (ids, source [x, y] list, map-frame [x, y] list, snag
    flags). --tree positions (no snags), or the trees of --trees (all, those of --tree-id, those
    within --within m of the start; a tree is a snag when the list's class says so).
    ValueError / OSError naming the input when it is bad."""
    import numpy as np
    from sylva import mission, planning

    if args.trees and args.tree:
        raise ValueError("give the targets either as --tree X,Y or as --trees FILE, not both")
    if not args.trees and (args.tree_id or args.within is not None):
        raise ValueError("--tree-id and --within select trees of a --trees FILE; none was given")
    if not args.trees and not args.tree:
        raise ValueError("no target: give --tree X,Y (repeatable) or --trees FILE (a tree list, e.g. from 'sylva detect')")
    if args.tree:
        source = [_floats(t, 2, "--tree X,Y") for t in args.tree]
        ids = ["tree{}".format(k) for k in range(len(source))]
        snags = [False] * len(source)
        what = "--tree"
    else:
        if not os.path.exists(args.trees):
            raise OSError("tree list {} (--trees) does not exist".format(args.trees))
        listed = mission.load_tree_list(args.trees)
        if not listed:
            raise ValueError("tree list {} (--trees) holds no tree".format(args.trees))
        wanted = _tree_ids(args.tree_id or [])
        if wanted:
            known = {t.id for t in listed}
            missing = [i for i in wanted if i not in known]
            if missing:
                raise ValueError("tree list {} (--trees) has no tree with id {} (its ids: {})".format(
                    args.trees, ", ".join(missing), ", ".join(sorted(known)[:20]) + (" ..." if len(known) > 20 else "")))
            listed = [t for t in listed if t.id in set(wanted)]
        if args.within is not None:
            if not (args.within > 0 and math.isfinite(args.within)):
                raise ValueError("--within must be a positive distance in metres (got {})".format(args.within))
            near = [t for t in listed if math.hypot(t.position_m[0] - start_xy[0], t.position_m[1] - start_xy[1])
                    <= args.within]
            if not near:
                raise ValueError("tree list {} (--trees): no tree within {} m of the start {:.3f}, {:.3f} (source "
                                 "coordinates, like the list's; is --start in the map frame?)".format(
                                     args.trees, args.within, start_xy[0], start_xy[1]))
            listed = near
        ids = [t.id for t in listed]
        source = [[float(t.position_m[0]), float(t.position_m[1])] for t in listed]
        snags = [bool(t.snag) for t in listed]
        what = "tree list {} (--trees)".format(args.trees)
    in_map = planning.targets_in_map(grid, [np.asarray(p, float) for p in source], what)
    return ids, source, [np.asarray(p, float) for p in in_map], snags


def _list_selection(args, planner, ids, trees, snags):
    """The target selection's config and candidates for the command's trees (map frame): every
    tree a candidate (no count, DBH or spacing rule), the command's planner and budget, a snag
    skipped unless --keep-snags. When the command plans the trees one by one from the start (one
    tree to plan, or --each), the check from the start is the full plan (first_solution_only
    off), the plan the command would make; for a mission of several trees it stops at the first
    path, as the mission planner plans the legs itself."""
    from sylva import mission

    cfg = mission.TargetSelectionConfig()
    cfg.count = len(trees)
    cfg.min_spacing_m = 0.0
    cfg.keep_snags = bool(args.keep_snags)
    cfg.planner = planner.config.planner.planner
    cfg.time_budget_s = planner.config.planner.time_budget_s
    to_plan = sum(1 for s in snags if args.keep_snags or not s)
    # With --reference-yaw the command plans each tree itself (the selection has no reference).
    cfg.first_solution_only = not ((args.each or to_plan == 1) and args.reference_yaw is None)
    cands = [mission.TargetTree(i, float(p[0]), float(p[1]), float("nan"), s) for i, p, s in zip(ids, trees, snags)]
    return cfg, cands


def search_start(args, grid, planner, start, ids, trees, snags):
    """--search-start: the start the mission's library finds with the trees
    (sylva.mission.find_start_and_targets, the search `sylva demo` makes): --start itself when
    it is valid and reaches a tree, else the valid start nearest it, else the valid starts near
    the map's edges and corners, keeping the one from which the most trees are reachable.
    Returns (the record for the JSON: found, start planned from (source coordinates),
    requested, from_stand_edge, searched, detail, message; the start Pose2 in the map frame
    (--start's when none is found); the selection from it, or None)."""
    from sylva import mission, planning

    cfg, cands = _list_selection(args, planner, ids, trees, snags)
    found = mission.find_start_and_targets(planner, start, cands, cfg)
    s, selection = found["start"], found["selection"]
    pose = s["pose"] if s["found"] else start
    src = planning.map_to_source(grid, pose)
    record = {"found": s["found"], "start": [src.x, src.y, src.yaw_rad], "moved_m": s["distance_m"] if s["found"] else None,
              "from_stand_edge": s["from_stand_edge"], "edge_poses_searched": s["searched"],
              "detail": s["check"]["detail"], "message": selection["message"] if selection else None}
    if not s["found"]:
        print("sylva plan: no valid start found (--search-start): " + s["check"]["detail"], file=sys.stderr)
    elif selection is not None and not selection["selected"]:
        print("sylva plan: no tree is reachable from any start found (--search-start): " + selection["message"],
              file=sys.stderr)
    return record, pose, selection


def select_from_list(args, planner, start, ids, trees, snags, selection=None):
    """The tree list's trees through the mission's target selection
    (sylva.mission.select_reachable_targets on `planner` from `start`, both in the map frame,
    with _list_selection's config), or `selection`, its answer already made from `start` (by
    search_start). The command takes the selection's full plan of a tree instead of planning
    it a second time (_list_selection).
    Returns (indices of the trees to plan, the selection's record: message and each tree's
    verdict and detail, the selection's plan of each tree to plan: a PlanResult, or None for a
    tree not checked). ValueError naming the list when every tree is a snag."""
    from sylva import mission

    cfg, cands = _list_selection(args, planner, ids, trees, snags)
    sel = selection if selection is not None else mission.select_reachable_targets(planner, start, cands, cfg)
    verdicts = [{"tree_id": c["id"], "verdict": c["verdict"], "detail": c["detail"]} for c in sel["candidates"]]
    keep = [k for k, v in enumerate(verdicts) if v["verdict"] != "snag"]
    for v in verdicts:
        if v["verdict"] == "snag":
            print("sylva plan: tree {} skipped: {}".format(v["tree_id"], v["detail"]), file=sys.stderr)
    if not keep:
        raise ValueError("tree list {} (--trees): every tree to plan is a snag (class snag: {}); a snag is no harvest "
                         "target, pass --keep-snags to plan snags too".format(args.trees, ", ".join(ids)))
    record = {"message": sel["message"], "keep_snags": cfg.keep_snags, "first_solution_only": cfg.first_solution_only,
              "candidates": verdicts}
    return keep, record, [sel["candidates"][k]["plan"] for k in keep]


def _run(args):
    from sylva import core, machine, planning
    from sylva.demo_mission import mission_config
    from sylva.mapping_job import map_traversability, with_map_traversability
    from sylva.planning_plot import plot_plan

    grid = load_planning_map(args.map)
    sx, sy, syaw = _floats(args.start, 3, "--start X,Y,YAW")
    ids, source_trees, trees, snags = targets(args, grid, (sx, sy))
    model = machine.MachineModel.from_yaml_file(args.machine) if args.machine else machine.MachineModel.heap_default()
    # The machine file's kinematics: the arm and wheels the approach poses' swing check moves.
    kinematics = machine.HeapKinematicsConfig.from_yaml_file(args.machine) if args.machine \
        else machine.HeapKinematicsConfig.heap_default()
    cfg = planning_config(args)
    traversability, traversability_from = map_traversability(args.map)
    with_map_traversability(cfg, traversability)
    if traversability_from.startswith("defaults"):
        print("sylva plan: the contact layer of a start inside a trunk's margin uses the {}".format(traversability_from),
              file=sys.stderr)
    layers = planning.add_planning_layers(grid, known_stems(args.stems, grid) if args.stems else None, cfg.layers)
    cfg.build_layers = False  # just built, with the known stems
    if not grid.has(cfg.planner.occupancy.layer):
        raise ValueError("map {} has no layer '{}' (layers: {})".format(args.map, cfg.planner.occupancy.layer,
                                                                        ", ".join(grid.layers)))
    planner = planning.HarvestPlanner(grid, cfg, model, kinematics)
    start = planning.source_to_map(grid, core.Pose2(sx, sy, syaw))
    start_search, searched = None, None
    if args.search_start:
        start_search, start, searched = search_start(args, grid, planner, start, ids, trees, snags)
        sx, sy, syaw = start_search["start"]
        start_search["requested"] = _floats(args.start, 3, "--start X,Y,YAW")
    start_map = (start.x, start.y, start.yaw_rad)
    start_check = planner.check_start(start)
    reference = None if args.reference_yaw is None else float(args.reference_yaw)
    if reference is not None and not math.isfinite(reference):
        raise ValueError("--reference-yaw must be a finite angle in radians (got {})".format(args.reference_yaw))
    selection = None
    selected_plans = [None] * len(trees)
    if args.trees:
        keep, selection, selected_plans = select_from_list(args, planner, start, ids, trees, snags, searched)
        ids, source_trees, trees = ([v[k] for k in keep] for v in (ids, source_trees, trees))
        if reference is not None:
            selected_plans = [None] * len(trees)  # the selection plans without a reference heading

    def plan_one(k):
        # A tree the selection checked from the start already has its plan (the same call).
        if selected_plans[k] is not None:
            return selected_plans[k]
        return planner.plan(start, trees[k], reference_yaw_rad=reference)

    out_png = args.png or os.path.splitext(args.output)[0] + ".png"
    frame = {"frame": "source", "geo_origin": [float(v) for v in grid.geo_origin]}
    if len(trees) == 1 and not args.each:
        plan = plan_one(0)
        result = _source_plan_dict(grid, plan)
        result.update(start=[sx, sy, syaw], tree=source_trees[0], tree_id=ids[0], planner=cfg.planner.planner, **frame)
        plot_plan(out_png, grid, plan, start_map, trees[0], footprint=model.path_footprint(),
                  title="{}: {}".format(cfg.planner.planner, plan.status_name), layer=cfg.planner.occupancy.layer)
    elif args.each:
        found = [plan_one(k) for k in range(len(trees))]
        plans = []
        for tid, src, plan in zip(ids, source_trees, found):
            d = _source_plan_dict(grid, plan)
            d.update(tree_id=tid, tree=src)
            plans.append(d)
        reached = [k for k, d in enumerate(plans) if d["status"] == "success"]
        result = {"start": [sx, sy, syaw], "planner": cfg.planner.planner, "plans": plans, "trees": source_trees,
                  "reached": len(reached), "status": "success" if reached else "no_path", **frame}
        first = reached[0] if reached else 0
        plot_plan(out_png, grid, found[first], start_map, trees[first],
                  footprint=model.path_footprint(), title="{} of {} trees reached".format(len(reached), len(plans)),
                  targets=trees, layer=cfg.planner.occupancy.layer)
    else:
        # As HarvestMission orders its trees: the mission's mission_planner with its planner.
        mcfg = mission_config().mission_planner
        mcfg.planner = cfg.planner
        mcfg.order = args.order
        mission = planner.plan_mission(start, trees, mcfg)
        result = {
            "start": [sx, sy, syaw], "trees": source_trees, "tree_ids": ids, "order": list(mission.order),
            "method": mission.method, "total_length_m": mission.total_length_m,
            "estimated_operator_length_m": mission.estimated_operator_length_m,
            "estimated_length_m": mission.estimated_length_m,
            "skipped": [{"index": s.index, "tree_id": ids[s.index], "position": source_trees[s.index],
                         "reason": s.reason} for s in mission.skipped],
            "legs": [_source_plan_dict(grid, leg) for leg in mission.legs],
            "status": "success" if mission.legs else "no_path", **frame,
        }
        if mission.legs:
            plot_plan(out_png, grid, mission.legs[0], start_map, trees[mission.order[0]],
                      footprint=model.path_footprint(), title="mission: first leg", targets=trees,
                      layer=cfg.planner.occupancy.layer)
    result["start_check"] = start_check
    if start_search is not None:
        result["start_search"] = start_search
    if selection is not None:
        result["selection"] = selection
    result["planning_layers"] = dict(layers, drive_layer=cfg.planner.occupancy.layer,
                                     arm_layer=cfg.reach_occupancy.layer, trunks_checked=planner.trunk_count,
                                     traversability_from=traversability_from)
    if not start_check["ok"]:
        print("sylva plan: the start pose is not valid ({}): {}".format(start_check["reason"], start_check["detail"]),
              file=sys.stderr)
    result["png"] = out_png
    with open(args.output, "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps({k: result[k] for k in result if k not in ("path", "legs", "plans")}, indent=1))
    if args.each:
        for d in result["plans"]:
            print("tree {}: {}{}".format(d["tree_id"], d["status"], "" if d["status"] == "success" else ": " + d["message"]))
    return 0 if result["status"] == "success" else 3


def register(subparsers):
    """Adds ``sylva plan`` to the command's verbs."""
    p = subparsers.add_parser("plan", help="plan an approach pose and a path to a tree on a map",
                              description=__doc__)
    p.add_argument("--map", required=True, help="map folder (map.sylvamap), .sylvamap file or .npz")
    p.add_argument("--start", required=True,
                   help="start pose X,Y,YAW (m, m, rad) in the cloud's (source) coordinates, like the tree list's and "
                        "every other verb's output; converted to the map frame with the map's geo_origin")
    p.add_argument("--tree", action="append",
                   help="tree position X,Y (m, source coordinates; repeat for a mission)")
    p.add_argument("--trees", help="tree list CSV / GeoJSON (source coordinates, e.g. from 'sylva detect'): plan every "
                                   "tree of it, or those of --tree-id / --within")
    p.add_argument("--tree-id", action="append", help="plan only these trees of --trees (ids, comma-separated or repeated)")
    p.add_argument("--keep-snags", action="store_true",
                   help="plan the snags of --trees too (class snag: dead stems broken off, no crown; default: "
                        "skipped as the mission's target selection skips them)")
    p.add_argument("--within", type=float, help="plan only the trees of --trees within this distance (m) of the start")
    p.add_argument("--each", action="store_true",
                   help="plan every target on its own from the start (an approach pose per tree) instead of one mission")
    p.add_argument("--config", help="BasePlannerConfig YAML (default: the mission's planner)")
    p.add_argument("--stems", help="known stems (tree list CSV / GeoJSON with dbh_m, e.g. from 'sylva detect', in the "
                                   "cloud's coordinates) marked as trunks in the planning layers")
    p.add_argument("--machine", help="machine YAML (default: HEAP, config/machines/heap.yaml)")
    p.add_argument("--planner", choices=["rrtstar", "rrtconnect", "informed_rrtstar", "bitstar", "rrtconnect_rrtstar",
                                         "hybrid_astar"], help="path planner (default: the mission's, hybrid_astar)")
    p.add_argument("--time-budget", type=float, help="planning time budget in seconds (default 5)")
    p.add_argument("--time-budget-clock", choices=["cpu", "wall"],
                   help="measure the budget in CPU time of the planning thread (default, the paper's) or wall time")
    p.add_argument("--seed", type=int, help="OMPL seed for a reproducible plan")
    p.add_argument("--layer", help="drive layer the footprints are checked on (default: drive_occupancy, built from "
                                   "the map's occupancy and stems)")
    p.add_argument("--reference-yaw", type=float,
                   help="the heading (rad) the tree was found reachable from, e.g. the mission's start heading when "
                        "--start is where the machine stands after an earlier tree: the approach candidates spaced "
                        "from it are planned to first, those around --start's heading if they give no path (as the "
                        "mission plans a later tree; one target or --each: a mission of several trees takes its "
                        "start's heading)")
    p.add_argument("--search-start", action="store_true",
                   help="when --start is not valid (footprint on an obstacle, boxed in) or no target is reachable "
                        "from it: plan from the valid start nearest it, else from the valid start near the map's "
                        "edges and corners from which the most targets are reachable (the mission's start search, "
                        "as `sylva demo` makes it); the JSON's start_search says what was tried")
    p.add_argument("--order", default="optimized", choices=["optimized", "operator"], help="mission order")
    p.add_argument("-o", "--output", required=True, help="plan JSON")
    p.add_argument("--png", help="plot (default: the JSON's name with .png)")
    p.set_defaults(func=_run)
