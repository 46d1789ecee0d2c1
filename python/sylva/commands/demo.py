"""``sylva demo -o DIR``: the main job. Generates a simulated forest stand, maps it as a
person with a handheld scanner would, builds elevation, traversability and occupancy
maps, scores them against the simulator's ground truth, and writes everything (LAS,
GeoTIFF, PNG, JSON) to DIR, printing progress."""
import json
import os
import sys
import time

import numpy as np


def _say(message):
    print("sylva demo: " + message, file=sys.stderr, flush=True)


def _run(args):
    from .. import io, mapping, sim
    from ..evaluation.mapping import evaluate_map, ground_return_counts
    from ..mapping_job import StageProgress, load_pipeline_config, write_map_outputs
    from ..plots import save_map_overview

    t_start = time.monotonic()
    out = args.output
    os.makedirs(out, exist_ok=True)

    forest = sim.ForestConfig()
    forest.size_x_m = forest.size_y_m = float(args.size)
    forest.density_trees_per_m2 = float(args.density)
    forest.layout = args.scenario
    forest.seed = int(args.seed)
    forest.apply_clutter_level(args.clutter)
    _say("1/4 generating a {} stand of {:.0f} x {:.0f} m at {} trees/m^2 (seed {})".format(
        args.scenario, forest.size_x_m, forest.size_y_m, forest.density_trees_per_m2, forest.seed))
    world = sim.ForestWorld.generate(forest)
    forest.save(os.path.join(out, "world.yaml"))
    with open(os.path.join(out, "ground_truth.json"), "w") as f:
        f.write(world.ground_truth_json())
    _say("    {} trees".format(len(world.trees)))

    _say("2/4 simulating the handheld mapping walk (Ouster OS-1 64)")
    walk = sim.HandheldWalkConfig()
    walk.seed = int(args.seed)
    t0 = time.monotonic()
    run = sim.simulate_handheld_walk(world, walk)
    cloud_path = os.path.join(out, "mapping_cloud.las")
    io.write_point_cloud(cloud_path, run.cloud)
    _say("    {:,} points over a {:.0f} m walk in {:.1f} s -> {}".format(
        len(run.cloud), run.walk_length_m, time.monotonic() - t0, cloud_path))

    _say("3/4 building the maps at {} m".format(args.resolution))
    config = load_pipeline_config(args.config, args.resolution)
    eps = 1e-6
    config.elevation.bounds_m = [0.0, 0.0, forest.size_x_m - eps, forest.size_y_m - eps]
    result = mapping.MapPipeline(config).run_from_file(cloud_path, None, StageProgress())

    _say("4/4 scoring against ground truth and writing outputs")
    truth = world.ground_truth_map(config.elevation.resolution_m)
    # The LAS round trip re-centres coordinates; evaluate with the cloud as read back.
    scores = evaluate_map(result.map, truth, ground_return_counts(result.map, run.cloud, run.surface_class))
    summary = write_map_outputs(result, out, config, source=os.path.abspath(cloud_path), extra_summary={
        "scenario": {"layout": args.scenario, "density_trees_per_m2": args.density, "seed": args.seed,
                     "size_m": args.size, "clutter": args.clutter, "trees": len(world.trees)},
        "mapping_walk": {"points": len(run.cloud), "length_m": run.walk_length_m},
        "accuracy": scores,
        "total_s": time.monotonic() - t_start,
    })
    trajectory = np.array([[p.translation[0], p.translation[1]] for p in run.trajectory])
    trees = [(t.position[0], t.position[1]) for t in world.trees]
    save_map_overview(result.map, os.path.join(out, "maps_overview.png"), trees=trees, trajectory=trajectory,
                      title="sylva demo: {} stand, {} trees/m^2, seed {}".format(args.scenario, args.density, args.seed))
    _say("ground RMSE {:.3f} m, outliers {:.2%}, trunk cells obstacle {:.1%}, open ground free {:.1%}".format(
        scores["ground_rmse_m"], scores["ground_outlier_fraction"], scores["trunk_obstacle_fraction"],
        scores["open_ground_free_fraction"]))
    _say("done in {:.1f} s; see {}/summary.json and maps_overview.png".format(summary["total_s"], out))
    if args.json:
        print(json.dumps(summary, indent=2))
    return 0


def register(subparsers):
    p = subparsers.add_parser("demo", help="the main job: simulate a stand, map it, write maps and a summary")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--density", type=float, default=0.14, help="trees per m^2 (paper's test site: about 0.14)")
    p.add_argument("--scenario", choices=["alley", "unstructured", "uniform"], default="alley")
    p.add_argument("--size", type=float, default=40.0, help="stand size in metres (square)")
    p.add_argument("--clutter", choices=["none", "low", "medium", "high"], default="medium")
    p.add_argument("--resolution", type=float, default=0.1, help="map cell size in metres")
    p.add_argument("--config", help="YAML map pipeline config (sections elevation / traversability / occupancy)")
    p.add_argument("--json", action="store_true", help="also print the summary as JSON")
    p.set_defaults(func=_run)
