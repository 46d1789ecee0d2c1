"""``sylva console``: the operator's console, a web page to select the trees, correct the map,
plan, and run and watch the mission (docs/console.md).

Without arguments it opens the default simulated stand of ``sylva demo`` (built once into
~/.cache/sylva/console, then reused). --map DIR opens a map folder written by ``sylva map``
or ``sylva demo``; --cloud CLOUD maps a point cloud first (into --map DIR, or a folder in
the cache) and detects its trees; --trees CSV gives the detected trees instead (CSV or
GeoJSON as ``sylva detect`` writes them). The mission runs on the simulated machine (--machine
sim) or on the simulated machine behind the HEAP CAN bus (--machine can); it needs a
simulated stand (world.yaml in the folder).

The server listens on 127.0.0.1; on any other --host every request needs the token (printed
in the URL, or --token).
"""
import argparse
import os


def _cache_folder_for(cloud):
    from ..console.stand import default_demo_folder

    name = os.path.splitext(os.path.basename(cloud))[0]
    return os.path.join(os.path.dirname(default_demo_folder()), name)


def open_console(args):
    """The Console for the command's arguments (building the stand when needed)."""
    from ..console.service import Console
    from ..console.stand import (MAP_FILE, Stand, build_demo_stand, cloud_record, default_demo_folder,
                                 record_map_source, say, why_map_again)
    from .map import map_file

    folder = args.map
    cloud = None  # the cloud's bytes (cloud_record), hashed once for the map and the trees
    if args.cloud:
        if not os.path.isfile(args.cloud):
            raise OSError("--cloud {}: no such file".format(args.cloud))
        folder = folder or _cache_folder_for(args.cloud)
        cloud = cloud_record(args.cloud)
        why = why_map_again(folder, cloud, args.resolution)
        if why is not None:
            say("mapping {} into {} (sylva map){}".format(args.cloud, folder, why))
            # The map verb's own call (parameters chosen from the cloud), with the bytes just hashed.
            map_file(args.cloud, folder, resolution_m=args.resolution,
                     source_bytes={"size": cloud["size"], "sha256": cloud["sha256"]})
            record_map_source(folder, cloud, args.resolution)
    elif folder is None:
        folder = default_demo_folder()
        if not os.path.isfile(os.path.join(folder, MAP_FILE)):
            build_demo_stand(folder)
    elif not os.path.isdir(folder):
        raise OSError("--map {}: no such folder".format(folder))
    stand = Stand(folder, trees_csv=args.trees, cloud=args.cloud, cloud_bytes=cloud)
    return Console(stand, machine=args.machine, planning_time_s=args.planning_time, seed=args.seed)


def _run(args):
    from ..console.server import LEAFLET_MISSING, leaflet_dir, serve
    from ..console.stand import say

    if leaflet_dir() is None:
        raise OSError(LEAFLET_MISSING)
    if not 0 <= args.port <= 65535:
        raise ValueError("--port must be 0-65535, got {}".format(args.port))
    console = open_console(args)
    say("{} x {} cells at {} m, {} detected trees, {} correction(s) from {}".format(
        console.stand.base_grid.cells_x, console.stand.base_grid.cells_y, console.stand.base_grid.resolution,
        len(console.stand.trees), len(console.stand.corrections), console.stand.corrections_path))
    for line in console.stand.trees_warnings:
        say("tree detection: " + line)
    console.render_pictures()
    if not console.stand.trees:
        say("no detected trees: give --trees CSV (from 'sylva detect') or --cloud CLOUD to detect them")

    def ready(url, token):
        print(url, flush=True)
        say("open {} in a browser (Ctrl-C stops the console)".format(url))

    try:
        serve(console, host=args.host, port=args.port, token=args.token, on_ready=ready)
    except KeyboardInterrupt:
        pass
    return 0


def register(subparsers):
    """Adds ``sylva console`` to the command's verbs (`subparsers`: the argparse sub-parsers of
    ``sylva``)."""
    p = subparsers.add_parser("console", help="the operator's console: a web page to select trees, correct the map, "
                                              "plan and watch the mission", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--map", metavar="DIR", help="map folder (sylva map / sylva demo output)")
    p.add_argument("--cloud", metavar="CLOUD", help="point cloud to map and detect trees in")
    p.add_argument("--trees", metavar="CSV", help="detected trees (CSV or GeoJSON, e.g. from sylva detect)")
    p.add_argument("--machine", choices=["sim", "can"], default="sim",
                   help="sim: the MuJoCo machine; can: the same machine behind the HEAP CAN bus")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; any other needs "
                                                       "the token)")
    p.add_argument("--port", type=int, default=8080, help="port (0: any free one)")
    p.add_argument("--token", help="the access token off loopback (default: a new random one, printed)")
    p.add_argument("--resolution", type=float, help="cell size when mapping --cloud (m; default: as sylva map chooses)")
    p.add_argument("--planning-time", type=float, default=5.0, help="planning budget per tree (s, the paper's 5 s)")
    p.add_argument("--seed", type=int, default=1, help="seed of the planner and the simulated machine")
    p.set_defaults(func=_run)
