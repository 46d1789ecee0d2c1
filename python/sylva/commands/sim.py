"""``sylva sim world -o DIR``: generates a seeded forest stand (paper Sec. 9.2 plus
terrain and clutter), simulates the handheld mapping walk over it and writes

* ``world.yaml``          the ForestConfig (regenerates the identical world),
* ``ground_truth.json``   terrain function + height grid, trees, clutter,
* ``mapping_cloud.las``   the map cloud a person with the sensor module records,
* ``walk.yaml``           the HandheldWalkConfig used.
"""
import os
import sys
import time


def _say(message):
    print("sylva sim: " + message, file=sys.stderr, flush=True)


def _parse_size(text):
    parts = [p for p in text.replace("x", ",").split(",") if p.strip()]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError("--size must be X,Y in metres (e.g. 40,40), got '{}'".format(text))
    if len(values) == 1:
        values = values * 2
    if len(values) != 2:
        raise ValueError("--size must be X,Y in metres (e.g. 40,40), got '{}'".format(text))
    return values


def _las_writer():
    """sylva.io.write_point_cloud, or a clear error if the io module is not built."""
    try:
        from .. import io  # noqa: F401
        writer = io.write_point_cloud
    except (ImportError, AttributeError):
        raise OSError("LAS writing is unavailable: this build of sylva has no sylva.io.write_point_cloud "
                      "(the io module is missing); refusing to write another format instead")
    return writer


def _world(args):
    from .. import sim

    config = sim.ForestConfig.load(args.config) if args.config else sim.ForestConfig()
    if args.seed is not None:
        config.seed = args.seed
    if args.density is not None:
        config.density_trees_per_m2 = args.density
    if args.layout is not None:
        config.layout = args.layout
    if args.size is not None:
        config.size_x_m, config.size_y_m = _parse_size(args.size)
    if args.clutter is not None:
        config.apply_clutter_level(args.clutter)
    config.validate()
    walk = sim.HandheldWalkConfig.load(args.walk_config) if args.walk_config else sim.HandheldWalkConfig()
    walk.seed = config.seed
    if args.keyframe_spacing is not None:
        walk.keyframe_spacing_m = args.keyframe_spacing
    walk.validate()
    write_cloud = None if args.no_cloud else _las_writer()

    out = args.output
    os.makedirs(out, exist_ok=True)
    t0 = time.monotonic()
    _say("generating a {:.0f} x {:.0f} m stand, layout {}, {} trees/m^2 (seed {})".format(
        config.size_x_m, config.size_y_m, config.layout, config.density_trees_per_m2, config.seed))
    world = sim.ForestWorld.generate(config)
    config.save(os.path.join(out, "world.yaml"))
    with open(os.path.join(out, "ground_truth.json"), "w") as f:
        f.write(world.ground_truth_json())
    _say("  {} trees, {} stumps, {} logs, {} rocks, {} bushes ({:.1f} s)".format(
        len(world.trees), len(world.stumps), len(world.logs), len(world.rocks), len(world.bushes),
        time.monotonic() - t0))
    if write_cloud is None:
        _say("--no-cloud: skipping the mapping walk")
        return 0
    walk.save(os.path.join(out, "walk.yaml"))
    _say("simulating the handheld mapping walk ({}, keyframe every {} m)".format(
        walk.lidar.name, walk.keyframe_spacing_m))
    last = [-1]

    def progress(stage, fraction):
        step = int(fraction * 10)
        if step != last[0]:
            last[0] = step
            _say("  {} {:3.0f}%".format(stage, 100.0 * fraction))

    t1 = time.monotonic()
    run = sim.simulate_handheld_walk(world, walk, progress)
    path = os.path.join(out, "mapping_cloud.las")
    write_cloud(path, run.cloud)
    _say("  {:,} points ({:,} before voxel filter) over a {:.0f} m walk in {:.1f} s -> {}".format(
        len(run.cloud), run.raw_points, run.walk_length_m, time.monotonic() - t1, path))
    _say("done in {:.1f} s".format(time.monotonic() - t0))
    return 0


def register(subparsers):
    """Adds ``sylva sim`` (world, drive) to the command's verbs."""
    p = subparsers.add_parser("sim", help="simulated forests with ground truth (world, mapping cloud)")
    sub = p.add_subparsers(dest="sim_command", metavar="SUBCOMMAND")
    sub.required = True
    w = sub.add_parser("world", help="generate a stand: world.yaml, ground_truth.json, mapping_cloud.las")
    w.add_argument("-o", "--output", required=True, help="output folder (created)")
    w.add_argument("--seed", type=int, help="random seed (default: the config's, 1)")
    w.add_argument("--density", type=float, help="trees per m^2 (paper: 0.01-0.3; test site ~0.14)")
    w.add_argument("--layout", choices=["alley", "unstructured", "uniform"], help="stand layout (default alley)")
    w.add_argument("--size", help="stand size X,Y in metres (default 40,40)")
    w.add_argument("--clutter", choices=["none", "low", "medium", "high"], help="clutter preset")
    w.add_argument("--config", help="ForestConfig YAML (command-line options override it)")
    w.add_argument("--walk-config", help="HandheldWalkConfig YAML")
    w.add_argument("--keyframe-spacing", type=float, help="metres walked between LiDAR keyframes")
    w.add_argument("--no-cloud", action="store_true", help="write the world and ground truth only")
    w.set_defaults(func=_world)
    from ..simdrive import add_drive_parser
    from ..standgen.cli import add_standgen_parser

    add_drive_parser(sub)
    add_standgen_parser(sub)
