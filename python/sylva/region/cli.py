"""The multi-file forms of ``sylva map`` and ``sylva detect``: their extra options and the
dispatch to sylva.region (more than one input, a folder or glob, or a tiling option)."""
import glob
import os
import sys

from .cluster import JobInterrupted


def add_arguments(parser):
    """The tiling and cluster options shared by ``sylva map`` and ``sylva detect``."""
    g = parser.add_argument_group("many files (sylva.region, on Dask distributed; docs/region.md)")
    g.add_argument("--tile-size", type=float, help="tile edge in metres (the job runs tiled with it). map: by "
                                                   "default the tile grid that puts the fewest points (with the "
                                                   "halos) on the busiest worker, with a tile per worker at least "
                                                   "and a tile's points within a worker's memory; detect: a whole "
                                                   "number of the stand detector's tiles, default 100 m)")
    g.add_argument("--halo", type=float, help="halo around each tile in metres (map: default the reach of the "
                                              "mapper's stages, mapping.required_halo_m, with which tiled maps "
                                              "are exact; detect: the stand detector's tile_overlap_m, default "
                                              "1.5; docs/region.md)")
    g.add_argument("--scheduler", help="address of a running Dask scheduler, tcp://HOST:PORT "
                                       "(default: a LocalCluster on this machine)")
    g.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")


def wants_region(args, inputs):
    """True when the job is a regional one: several inputs, a folder or a glob, or any of the
    tiling or cluster options."""
    if len(inputs) > 1 or any(os.path.isdir(p) or glob.has_magic(p) for p in inputs):
        return True
    return any(getattr(args, name, None) is not None for name in ("tile_size", "halo", "scheduler", "workers"))


def _run(command, job, job_dir):
    """Runs job(); Ctrl-C exits with 130 and says how to resume."""
    try:
        job()
    except JobInterrupted as exc:
        print("sylva {}: {}".format(command, exc), file=sys.stderr)
        return 130
    except KeyboardInterrupt:  # before the tiles were submitted, or while the cluster stopped
        print("sylva {}: interrupted; the tiles finished so far are in {}; run the same command again to "
              "{} the rest".format(command, os.path.join(job_dir, "tiles.jsonl"), command), file=sys.stderr)
        return 130
    return 0


def run_map(args, inputs):
    """``sylva map`` on many files: map_tiles() of the expanded `inputs` with the options of
    the parsed `args` (argparse.Namespace of ``sylva map`` and add_arguments()). Returns the
    exit code: 0, or 130 after Ctrl-C (saying how to resume); map_tiles()'s OSError or
    ValueError on bad input."""
    from .map_job import map_tiles

    return _run("map", lambda: map_tiles(
        inputs, args.output, resolution_m=args.resolution, config_path=args.config, sensor=args.sensor,
        corrections=args.corrections, quiet=args.quiet, tile_size_m=args.tile_size, halo_m=args.halo,
        scheduler=args.scheduler, workers=args.workers), args.output)


def run_detect(args, inputs):
    """``sylva detect`` on many files: detect_tiles() (the regional stand inventory) of
    `inputs` with the options of the parsed `args`. Returns the exit code: 0, or 130 after
    Ctrl-C. ValueError when `args` asks for --mode local or --expected, which take one
    cloud; detect_tiles()'s OSError or ValueError on bad input."""
    from .detect_job import detect_tiles, job_dir

    if args.mode != "stand":
        raise ValueError("several files, folders or the tiling options need --mode stand (the regional inventory); "
                         "--mode local runs on one cloud")
    if args.expected:
        raise ValueError("--expected is for --mode local on one cloud")
    return _run("detect", lambda: detect_tiles(
        inputs, args.output, tile_size_m=args.tile_size, halo_m=args.halo, config_path=args.config,
        sensor=args.sensor, scheduler=args.scheduler, workers=args.workers), job_dir(args.output))
