"""``sylva demo -o DIR``: the main job, a whole harvesting mission in the simulator.

1. generate a forest stand (--scenario alley, unstructured or uniform; --density, --seed)
   with ground truth;
2. map it with the simulated handheld walk and build the maps (elevation, traversability,
   occupancy), scored against the ground truth;
3. detect the trees in the mapping cloud (their stems join the planning layers), choose the
   start (the valid pose nearest the alley's end, the unstructured stand's clearing or the
   uniform stand's centre) and select the --trees trees the machine can reach from it;
4. re-localize the machine in the mapping cloud at the start, then drive, scan, detect and
   grab each target with the MuJoCo machine (sylva.mission.HarvestMission through the state
   estimator), printing progress, with faults injected on request;
5. write report.html (maps, planned vs driven paths, detections, arm manoeuvres, timeline),
   mission_log.jsonl and summary.json (the start, the selection with a verdict per
   candidate, trees grabbed or skipped with the reason, per-tree times) to DIR.

A mission that cannot start (no valid start, no reachable tree, no localization fix, a start
the map calls free that a trunk the map missed blocks in the simulated world) still writes its
summary and report saying why (and, for the blocked start, its mission_log.jsonl). --map-only stops after step 2. --cloud/--tree-list
take a real cloud and a tree list instead of the simulated stand (mapping and detection
only: the machine needs a simulated world; the maps are made as ``sylva map CLOUD
--resolution R`` makes them, the trees are detected as ``sylva detect CLOUD`` detects them,
and written to DIR/trees.csv and trees.geojson as it writes them). --resume
continues an interrupted mission from DIR's log. --stand takes a stand `sylva sim standgen`
wrote instead of generating one: the maps from its cloud.las as `sylva map` makes them, the
trees as `sylva detect` finds them, the simulator's world from its stems.csv,
ground_truth.json and terrain.asc in the map's frame, and the grabs scored against the true
axes of stems.csv (docs/stand_models.md).
"""
import argparse
import json
import os
import time

import numpy as np


def _map_outputs(args, world, out, say):
    from ..evaluation.mapping import evaluate_map, ground_return_counts
    from ..mapping_job import StageProgress, load_pipeline_config, write_map_outputs
    from .. import io
    from ..demo_mission import map_world

    t0 = time.monotonic()
    config = load_pipeline_config(args.config, args.resolution)  # without either: the paper's 0.1 m
    say("2/5 simulating the handheld mapping walk (Ouster OS-1 64) and building the maps at {} m".format(
        config.elevation.resolution_m))
    result, run = map_world(world, seed=args.seed, config=config, progress=StageProgress(quiet=args.quiet))
    cloud_path = os.path.join(out, "mapping_cloud.las")
    io.write_point_cloud(cloud_path, run.cloud)
    say("    {:,} points over a {:.0f} m walk, maps in {:.1f} s".format(len(run.cloud), run.walk_length_m,
                                                                      time.monotonic() - t0))
    truth = world.ground_truth_map(config.elevation.resolution_m)
    scores = evaluate_map(result.map, truth, ground_return_counts(result.map, run.cloud, run.surface_class))
    summary = write_map_outputs(result, out, config, source=os.path.abspath(cloud_path),
                                extra_summary={"accuracy": scores}, summary_name="map_summary.json")
    say("    ground RMSE {:.3f} m, trunk cells obstacle {:.1%}, open ground free {:.1%}".format(
        scores["ground_rmse_m"], scores["trunk_obstacle_fraction"], scores["open_ground_free_fraction"]))
    return result, run, scores, summary, config


def _run(args):
    from .. import demo_mission as dm
    from ..plots import save_map_overview

    def say(msg):
        if not args.quiet:
            dm.say(msg)

    t_start = time.monotonic()
    out = args.output
    os.makedirs(out, exist_ok=True)
    if args.trees < 1:
        raise ValueError("--trees must be >= 1, got {}".format(args.trees))
    if args.cloud:
        return _run_real(args, say)
    if args.stand:
        return _run_stand(args, say, t_start)

    say("1/5 generating a {} stand of {:.0f} x {:.0f} m at {} trees/m^2 (seed {})".format(
        args.scenario, args.size, args.size, args.density, args.seed))
    world = dm.make_world(args.seed, args.density, args.scenario, args.size, args.clutter)
    world.config.save(os.path.join(out, "world.yaml"))
    with open(os.path.join(out, "ground_truth.json"), "w") as f:
        f.write(world.ground_truth_json())
    say("    {} trees".format(len(world.trees)))

    result, run, scores, map_summary, map_config = _map_outputs(args, world, out, say)
    grid = result.map
    trees_truth = [(t.position[0], t.position[1]) for t in world.trees]
    walk = np.array([[p.translation[0], p.translation[1]] for p in run.trajectory])
    save_map_overview(grid, os.path.join(out, "maps_overview.png"), trees=trees_truth, trajectory=walk,
                      title="{} stand, {} trees/m^2, seed {}".format(args.scenario, args.density, args.seed))
    base = {"scenario": {"layout": args.scenario, "density_trees_per_m2": args.density, "seed": args.seed,
                         "size_m": args.size, "clutter": args.clutter, "trees": len(world.trees)},
            "mapping": dict(map_summary, walk_points=len(run.cloud), walk_length_m=run.walk_length_m)}
    from .. import mission
    if not args.map_only and not hasattr(mission, "HarvestMission"):
        say("sylva.mission.HarvestMission is not in this build: maps only")
        args.map_only = True
    if args.map_only:
        dm.write_json(os.path.join(out, "summary.json"), dict(base, total_s=time.monotonic() - t_start))
        say("done (maps only) in {:.1f} s; see {}".format(time.monotonic() - t_start, out))
        return 0

    say("3/5 detecting trees in the mapping cloud, choosing the start and selecting {} targets".format(args.trees))
    t0 = time.monotonic()
    detections, detection_setup = dm.profile_and_detect_trees(run.cloud)
    base["detection"] = dict(detection_setup, trees=len(detections))
    for w in detection_setup["warnings"]:
        say("detection: " + w)
    dm.add_detected_stems(grid, detections)  # trunks the map's stem layer missed: obstacles for the arm too
    truth_list = [{"x": t.position[0], "y": t.position[1], "dbh_m": t.dbh_m} for t in world.trees]
    prior_map = (lambda: dm.localization_map(run.cloud)) if args.localization == "scans" else None
    title = "sylva demo: {} stand, seed {}".format(args.scenario, args.seed)
    return _select_and_run(args, world, grid, map_config, detections, base, prior_map, truth_list, title, say,
                           t_start, t0)


def _select_and_run(args, world, grid, map_config, detections, base, prior_map, truth_list, title, say, t_start, t0):
    """Steps 3 (the start and the targets) to 5 (the report) on a world and its map (made with
    the MapPipelineConfig `map_config`), with the detections in the map frame; `prior_map`
    makes the localization's prior map (or None)."""
    from .. import demo_mission as dm
    from ..report import plot_arm, plot_detections, plot_paths, plot_timeline, write_report

    out = args.output
    # The start search, the selection and the mission plan on the map's planning layers with
    # the traversability parameters the map was made with (--config's), as `sylva plan` does.
    cfg = dm.mission_config(planning_time_s=args.planning_time, seed=args.seed, planner=args.planner,
                            traversability=map_config.traversability)
    base["planning_layers"] = {"traversability": cfg.layers.traversability.to_yaml(),
                               "traversability_from": "the parameters the map was made with (map_summary.json)"}
    planner = dm.harvest_planner(grid, cfg)
    listed = dm.load_targets(args.tree_list) if args.tree_list else None
    if listed is not None and args.stand:
        listed = dm.detections_in_map(grid, listed)  # a list of the stand's trees is in the cloud's coordinates
    found, targets, selection = dm.choose_start_and_select(world, grid, detections, count=args.trees, planner=planner,
                                                           listed=listed, keep_snags=args.keep_snags)
    base["start"] = {"preferred": found["preferred"], "found": found["found"], "check": found["check"],
                     "distance_from_preferred_m": found["distance_m"], "from_stand_edge": found["from_stand_edge"],
                     "stand_poses_searched": found["searched"],
                     "pose": [found["pose"].x, found["pose"].y, found["pose"].yaw_rad] if found["found"] else None}
    if not found["found"]:
        plot_detections(os.path.join(out, "detections.png"), grid, truth_list, detections, [])
        return _not_started(out, base, "no valid start pose for the machine: " + found["check"]["detail"], say,
                            t_start, detections=len(detections))
    start = tuple(base["start"]["pose"])
    say("    start ({:.1f}, {:.1f}, {:.0f} deg){}{}".format(
        start[0], start[1], np.degrees(start[2]),
        ", {:.1f} m from the layout's preferred start".format(found["distance_m"]) if found["distance_m"] > 0 else "",
        " (found from the stand's edge: no tree reachable from the layout's start)" if found["from_stand_edge"]
        else ""))
    base["selection"] = {k: selection[k] for k in ("message", "requested", "complete", "checked", "time_s")}
    base["selection"]["candidates"] = selection["candidates"]
    dm.write_json(os.path.join(out, "targets.json"), targets)
    say("    {} detections; {} ({:.1f} s)".format(len(detections), selection["message"], time.monotonic() - t0))
    plot_detections(os.path.join(out, "detections.png"), grid, truth_list, detections, targets)
    if not targets:
        return _not_started(out, base, selection["message"], say, t_start, detections=len(detections))
    say("    targets: " + ", ".join("{} ({:.1f}, {:.1f})".format(t["id"], t["x"], t["y"]) for t in targets))

    say("4/5 running the mission on the MuJoCo machine{}{}{}".format(
        " through the HEAP CAN bus (recorded to can_bus.log)" if args.can else "",
        " (faults: {})".format(", ".join(args.fault)) if args.fault else "", " (resuming)" if args.resume else ""))
    try:
        res = dm.run_mission(world, grid, targets, out, faults=args.fault, resume=args.resume,
                             stop_after_trees=args.stop_after, seed=args.seed, config=cfg, say_fn=say,
                             can_log=os.path.join(out, "can_bus.log") if args.can else None,
                             prior_map=prior_map() if prior_map is not None else None,
                             start=start, operator_offset=args.start_offset)
    except dm.StartRefused as refused:
        # The map's start is blocked in the world (a trunk the map missed): no tree was tried.
        why = str(refused)
        return _not_started(out, base, why, say, t_start, detections=len(detections), trees_selected=len(targets),
                            trees_pending=len(targets), mission_log="mission_log.jsonl",
                            trees=dm.not_started_trees(targets, why))
    say("    " + dm.localization_line(res["localization"]))

    say("5/5 writing the report")
    summary = dm.summarize(res, targets, extra=dict(base, detections=len(detections), total_s=time.monotonic() - t_start))
    dm.write_json(os.path.join(out, "summary.json"), summary)
    traj = res["trajectory"]
    np.savetxt(os.path.join(out, "trajectory.csv"), traj, delimiter=",", header="time_s,x_true,y_true,x_est,y_est",
               comments="")
    plot_paths(os.path.join(out, "paths.png"), grid, traj[:, 1:3],
               planned=[p["poses"] for p in res["planned_paths"]], outcomes=res["outcomes"],
               trees=targets, faults=res["faults"],
               title="planned ({}) vs driven path (ground truth) and targets; occupancy behind".format(
                   len(res["planned_paths"])))
    plot_arm(os.path.join(out, "arm.png"), res["arm"], dm.arm_phases(res["events"]))
    plot_timeline(os.path.join(out, "timeline.png"), res["events"], res["fault_events"])
    pictures = [("maps_overview.png", "Maps from the handheld walk: elevation, traversability, occupancy"),
                ("detections.png", "Trees detected in the mapping cloud, true trunks, selected targets"),
                ("paths.png", "Planned paths (dashed, every plan attempt) and the driven path of the machine, "
                              "the outcome per target"),
                ("arm.png", "Arm manoeuvres: joints and gripper over machine time"),
                ("timeline.png", "Mission timeline: tasks per tree, faults")]
    report = write_report(out, summary, pictures, res["events"],
                          title="{}, {} trees".format(title, len(targets)),
                          generator="sylva demo")
    tm = summary["times"]
    say("mission {}: {} of {} trees grabbed ({} skipped) in {:.0f} s machine time, {:.0f} s wall; per tree: "
        "computing {:.2f} s (planning, detection, control), physics + estimator {:.2f} s, LiDAR simulation "
        "{:.2f} s".format(summary["mission_status"], summary["trees_grabbed"], summary["trees_selected"],
                          summary["trees_skipped"], res["machine_time_s"], res["wall_time_s"],
                          tm["mean_compute_time_per_tree_s"] or float("nan"),
                          tm["mean_machine_step_time_per_tree_s"] or float("nan"),
                          tm["mean_sensor_time_per_tree_s"] or float("nan")))
    say("done in {:.1f} s; see {} and {}/summary.json".format(time.monotonic() - t_start, report, out))
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    return 0 if res["status"] in ("finished", "interrupted") else 4


def _not_started(out, base, why, say, t_start, **extra):
    """A mission that cannot start still leaves its summary and report, saying why; `extra`
    adds to (or replaces) the summary's fields, e.g. the selected trees it did not try."""
    from .. import demo_mission as dm
    from ..report import write_report

    summary = dict(base, mission_status="not_started", not_started_reason=why, trees_selected=0, trees_grabbed=0,
                   trees_grabbed_blind=0, trees_skipped=0, trees_pending=0, trees=[], times={},
                   total_s=time.monotonic() - t_start)
    summary.update(extra)
    dm.write_json(os.path.join(out, "summary.json"), summary)
    report = write_report(out, summary, [("maps_overview.png", "Maps from the handheld walk"),
                                         ("detections.png", "Trees detected in the mapping cloud")],
                          title="sylva demo: the mission did not start", generator="sylva demo")
    say("mission not started: " + why)
    say("see {} and {}/summary.json".format(report, out))
    return 3


def _run_stand(args, say, t_start):
    """A stand that `sylva sim standgen` wrote (--stand DIR): the maps from its cloud.las by
    `sylva map`'s call, the trees by `sylva detect`'s, the simulator's world from its
    stems.csv, ground_truth.json and terrain.asc in the map's frame
    (demo_mission.prepare_stand), then the start, the targets and the mission as on a
    generated stand."""
    from .. import demo_mission as dm
    from .. import mapping
    from ..mapping_job import StageProgress, write_map_outputs
    from ..plots import save_map_overview
    from ..report import plot_detections

    out, folder = args.output, args.stand
    name = os.path.basename(os.path.normpath(folder))
    say("1/5 reading the stand {} and building the maps from its cloud.las (as `sylva map` does)".format(folder))
    # The mission's maps are at the paper's cell (the simulated stand's, and sylva eval mission
    # --stand-model standgen's) unless --resolution says otherwise: a sparse stand's cloud
    # profiles as airborne, whose 1 m cells show no trunk to plan around or grab.
    resolution = args.resolution if args.resolution is not None else mapping.MapPipelineConfig().elevation.resolution_m
    stand = dm.prepare_stand(folder, resolution, args.config, StageProgress(quiet=args.quiet))
    grid, world = stand.grid, stand.world
    map_summary = write_map_outputs(stand.profiled.result, out, stand.profiled.setup.config,
                                    source=os.path.abspath(stand.cloud_path), summary_name="map_summary.json")
    say("    map {} x {} cells at {} m; the world: {} stems, {} stumps, {} logs, frame = the cloud's - ({:.0f}, "
        "{:.0f}, {:.0f})".format(grid.cells_x, grid.cells_y, grid.resolution, len(world.trees), len(world.stumps),
                                len(world.logs), *stand.origin))
    truth_list = [{"x": t.position[0], "y": t.position[1], "dbh_m": t.dbh_m} for t in world.trees]
    save_map_overview(grid, os.path.join(out, "maps_overview.png"), trees=[(t["x"], t["y"]) for t in truth_list],
                      title="standgen stand " + name)
    base = {"stand": {"folder": os.path.abspath(folder), "model": "sylva.standgen", "stems": len(stand.stems),
                      "stumps": len(world.stumps), "logs": len(world.logs), "frame_origin": stand.origin.tolist()},
            "mapping": dict(map_summary, setup_choices=list(stand.profiled.setup.choices))}
    if stand.unusable:
        plot_detections(os.path.join(out, "detections.png"), grid, truth_list, [], [])
        return _not_started(out, base, stand.unusable, say, t_start, detections=0)
    if args.map_only:
        dm.write_json(os.path.join(out, "summary.json"), dict(base, total_s=time.monotonic() - t_start))
        say("done (maps only) in {:.1f} s; see {}".format(time.monotonic() - t_start, out))
        return 0
    say("2/5 detecting trees in cloud.las (as `sylva detect` does)")
    t0 = time.monotonic()
    detections = stand.detect()
    stand.detected.write_csv(os.path.join(out, "trees.csv"))
    base["detection"] = dict(stand.detection_setup, trees=len(detections))
    for w in stand.detection_setup["warnings"]:
        say("detection: " + w)
    say("3/5 choosing the start and selecting {} targets".format(args.trees))
    prior_map = stand.prior_map if args.localization == "scans" else None
    title = "sylva demo: standgen stand {}".format(name)
    return _select_and_run(args, world, grid, stand.profiled.setup.config, detections, base, prior_map, truth_list,
                           title, say, t_start, t0)


def _run_real(args, say):
    """A real cloud (and optionally a tree list): maps, detections and the report; there is
    no machine to drive in a real scan, so the mission part is not run."""
    from .. import demo_mission as dm
    from .. import mapping, planning
    from ..mapping_job import StageProgress, file_map_request, profiled_summary, write_map_outputs
    from ..plots import save_map_overview
    from ..report import plot_detections, write_report

    out = args.output
    say("1/3 reading {} and building the maps".format(args.cloud))
    # `sylva map CLOUD --resolution R [--config YAML]`'s own call and request: the parameters
    # chosen from the cloud's profile, the options over them.
    profiled = mapping.profile_and_map_file(args.cloud, file_map_request("auto", args.resolution, args.config), None,
                                           StageProgress(quiet=args.quiet))
    result = profiled.result
    map_summary = write_map_outputs(result, out, profiled.setup.config, source=os.path.abspath(args.cloud),
                                    extra_summary=profiled_summary(profiled), summary_name="map_summary.json")
    save_map_overview(result.map, os.path.join(out, "maps_overview.png"), title=os.path.basename(args.cloud))
    say("2/3 detecting trees")
    # `sylva detect CLOUD`'s own call on the file (as the console's), so the demo's trees of a
    # file are the ones `sylva detect` writes, in the same trees.csv / trees.geojson.
    det, detection_setup, detected = dm.profile_and_detect_file_trees(args.cloud)
    detected.write_csv(os.path.join(out, "trees.csv"))
    detected.write_geojson(os.path.join(out, "trees.geojson"))
    for w in detection_setup["warnings"]:
        say("detection: " + w)
    origin = np.asarray(result.map.geo_origin, float)  # the reader's origin of the cloud, which the map keeps
    targets = dm.load_targets(args.tree_list)[: args.trees] if args.tree_list else []
    # Pictures in map coordinates: detections come in source coordinates.
    def shift(d):
        x, y = planning.source_to_map(result.map, np.array([d["x"], d["y"]], float))
        return dict(d, x=float(x), y=float(y))

    plot_detections(os.path.join(out, "detections.png"), None, [], [shift(d) for d in det],
                    [shift(t) for t in targets])
    summary = {"mission_status": "not_run (real cloud: no simulated machine)", "trees_selected": len(targets),
               "trees_grabbed": 0, "detections": len(det), "detection": dict(detection_setup, trees=len(det)),
               "source": os.path.abspath(args.cloud),
               "cloud_origin": origin.tolist(), "mapping_pipeline_s": map_summary["timings_s"]["pipeline_total"],
               "times": {}, "trees": []}
    dm.write_json(os.path.join(out, "summary.json"), summary)
    say("3/3 writing the report")
    write_report(out, summary, [("maps_overview.png", "Maps"), ("detections.png", "Detections")],
                 title="sylva demo on " + os.path.basename(args.cloud), generator="sylva demo")
    return 0


def _offset(text):
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(np.isfinite(v)):
        raise argparse.ArgumentTypeError("--start-offset must be three finite numbers DX,DY,DYAW (got '{}')".format(text))
    return tuple(v)


def register(subparsers):
    """Adds ``sylva demo`` to the command's verbs (`subparsers`: the argparse sub-parsers of
    ``sylva``)."""
    p = subparsers.add_parser("demo", help="the main job: a whole harvesting mission in the simulator, with a report",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--density", type=float, default=0.14, help="trees per m^2 (paper's test site: about 0.14)")
    p.add_argument("--scenario", choices=["alley", "unstructured", "uniform"], default="alley")
    p.add_argument("--trees", type=int, default=5, help="number of trees to select and grab")
    p.add_argument("--size", type=float, default=40.0, help="stand size in metres (square)")
    p.add_argument("--clutter", choices=["none", "low", "medium", "high"], default="medium")
    p.add_argument("--resolution", type=float,
                   help="map cell size in metres (default: the paper's 0.1 m for the missions, on the simulated stand "
                        "(or --config's) and on --stand; --cloud: chosen from the cloud's profile as `sylva map` "
                        "chooses it, 0.1 m for a ground-based scan, 1 m for an airborne one)")
    p.add_argument("--config", help="YAML map pipeline config (sections elevation / traversability / occupancy); its "
                                    "traversability parameters are also the mission's planning layers' (the contact "
                                    "layer), as `sylva plan` takes a map's")
    p.add_argument("--cloud", help="a real point cloud (LAS/LAZ/PCD/PLY) instead of the simulated stand")
    p.add_argument("--tree-list", help="target trees (CSV / GeoJSON) instead of the automatic selection")
    p.add_argument("--stand", metavar="DIR",
                   help="a stand `sylva sim standgen` wrote instead of the generated one: the maps and trees from its "
                        "cloud.las, the simulated world from its stems.csv, ground_truth.json and terrain.asc")
    p.add_argument("--keep-snags", action="store_true",
                   help="snags (dead stems broken off, no crown) are harvest candidates too (default: skipped)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND[:TREE]",
                   help="inject a fault for the TREE-th target (0-based): obstacle, missed_tree, arm_stall, "
                        "localization_dropout, localization_jump (repeatable)")
    p.add_argument("--can", action="store_true",
                   help="run the machine behind the HEAP CAN protocol (simulated controller on a virtual bus) "
                        "and record the whole bus to DIR/can_bus.log (candump format)")
    p.add_argument("--resume", action="store_true", help="continue the interrupted mission of DIR/mission_log.jsonl")
    p.add_argument("--stop-after", type=int, metavar="N", help="interrupt the mission after N tree outcomes")
    p.add_argument("--planning-time", type=float, default=5.0,
                   help="approach planning budget per call (s of planner CPU time; the paper's 5 s)")
    p.add_argument("--planner", default="hybrid_astar",
                   help="path planner of the mission (hybrid_astar, or the paper's rrtstar, ...)")
    p.add_argument("--localization", choices=["scans", "machine"], default="scans",
                   help="scans: the machine localizes by ICP of its sensor module's scans in the mapping cloud "
                        "(paper Sec. 5); machine: the simulator's own pose is the localization fix")
    p.add_argument("--start-offset", type=_offset, default=(0.0, 0.0, 0.0), metavar="DX,DY,DYAW",
                   help="how far the operator's start pose (given to the localization) is off the machine's true "
                        "pose (m, m, rad): the first fix is re-localized in the prior map around it")
    p.add_argument("--map-only", action="store_true", help="stop after the maps (no mission)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="also print the summary as JSON")
    p.set_defaults(func=_run)
