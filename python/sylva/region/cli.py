"""The multi-file forms of ``sylva map`` and ``sylva detect``: their extra options and the
dispatch to sylva.region (more than one input, a folder or glob, or a tiling option)."""
import glob
import os
import sys

from .cluster import JobInterrupted


def add_arguments(parser):
    """The tiling and cluster options shared by ``sylva map`` and ``sylva detect``."""
    g = parser.add_argument_group("many files (sylva.region, on Dask distributed; docs/region.md)")
    g.add_argument("--tile-size", type=float, help="tile edge in metres (default 100; the job runs tiled with it)")
    g.add_argument("--halo", type=float, help="halo around each tile in metres (default 10: docs/region.md)")
    g.add_argument("--scheduler", help="address of a running Dask scheduler, tcp://HOST:PORT "
                                       "(default: a LocalCluster on this machine)")
    g.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")


def wants_region(args, inputs):
    """True when the job is a regional one: several inputs, a folder or a glob, or any of the
    tiling or cluster options."""
    if len(inputs) > 1 or any(os.path.isdir(p) or glob.has_magic(p) for p in inputs):
        return True
    return any(getattr(args, name, None) is not None for name in ("tile_size", "halo", "scheduler", "workers"))


def _options(args):
    from .map_job import DEFAULT_HALO_M, DEFAULT_TILE_SIZE_M

    return {"tile_size_m": DEFAULT_TILE_SIZE_M if args.tile_size is None else args.tile_size,
            "halo_m": DEFAULT_HALO_M if args.halo is None else args.halo,
            "scheduler": args.scheduler, "workers": args.workers}


def run_map(args, inputs):
    from .map_job import map_tiles

    try:
        map_tiles(inputs, args.output, resolution_m=args.resolution, config_path=args.config, sensor=args.sensor,
                  corrections=args.corrections, quiet=args.quiet, **_options(args))
    except JobInterrupted as exc:
        print("sylva map: {}".format(exc), file=sys.stderr)
        return 130
    except KeyboardInterrupt:  # before the tiles were submitted, or while the cluster stopped
        print("sylva map: interrupted; the tiles finished so far are in {}; run the same command again to "
              "map the rest".format(os.path.join(args.output, "tiles.jsonl")), file=sys.stderr)
        return 130
    return 0
