"""Mission scripting: a small forest-alley stand, its map, one or two target trees, and
sylva.mission.HarvestMission on the MuJoCo machine; then the report pictures.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/mission_demo.py -o out/example_mission --trees 1
"""
import argparse
import os

from sylva import demo_mission as dm
from sylva.report import plot_paths, plot_timeline


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", default="out/example_mission")
    ap.add_argument("--trees", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fault", action="append", default=[], help="e.g. missed_tree:0 (see sylva demo --help)")
    args = ap.parse_args(argv)

    world = dm.make_world(seed=args.seed, trees_per_m2=0.14, layout="alley", size_m=30.0, clutter="low")
    result, walk = dm.map_world(world, seed=args.seed, resolution_m=0.2)
    detections = dm.detect_trees(walk.cloud)
    dm.add_detected_stems(result.map, detections)  # the detected trunks are obstacles for the arm too
    # The start nearest the alley's end, and the trees the machine can reach from it.
    start, targets, selection = dm.choose_start_and_targets(world, result.map, detections, count=args.trees)
    print(selection["message"])
    print("targets:", [(t["id"], round(t["x"], 1), round(t["y"], 1)) for t in targets])
    # The machine localizes itself by ICP of its LiDAR scans in the mapping cloud (paper Sec. 5).
    res = dm.run_mission(world, result.map, targets, args.output, faults=args.fault, seed=args.seed, start=start,
                         prior_map=dm.localization_map(walk.cloud))
    summary = dm.summarize(res, targets)
    dm.write_json(os.path.join(args.output, "summary.json"), summary)
    plot_paths(os.path.join(args.output, "paths.png"), result.map, res["trajectory"][:, 1:3], trees=targets,
               outcomes=res["outcomes"], faults=res["faults"])
    plot_timeline(os.path.join(args.output, "timeline.png"), res["events"], res["fault_events"])
    for t in summary["trees"]:
        print("{id}: {status} {reason} machine {machine_time_s:.0f} s, computing {compute_time_s:.2f} s".format(**t))
    print(dm.localization_line(res["localization"]))
    print("mission:", summary["mission_status"], "- log:", res["log_path"])
    return 0 if summary["mission_status"] == "finished" else 1


if __name__ == "__main__":
    raise SystemExit(main())
