"""``sylva map CLOUD -o DIR``: point cloud -> elevation, traversability and occupancy maps.

The parameters come from the cloud itself (sylva.mapping.profile_and_map_file: its density,
ground spacing, relief and scan geometry); ``--sensor`` and ``--resolution`` override the
guesses and ``--config`` any parameter. What was chosen and why is printed and written to
summary.json, and so is every warning about an empty or mostly unknown map."""
import os
import sys

from .. import mapping
from ..mapping_job import StageProgress, print_setup, profiled_summary, write_map_outputs
from ..region import cli as region_cli


def _run(args):
    if region_cli.wants_region(args, args.cloud):
        return region_cli.run_map(args, args.cloud)
    args.cloud = args.cloud[0]
    if not os.path.isfile(args.cloud):
        raise OSError("{}: no such file".format(args.cloud))
    if args.resolution is not None and not args.resolution > 0:
        raise ValueError("--resolution must be > 0, got {}".format(args.resolution))
    request = mapping.ProfileAndMapRequest()
    request.setup = mapping.MapSetupRequest(args.sensor, float(args.resolution or 0.0))
    if args.config:
        if not os.path.isfile(args.config):
            raise OSError("{}: no such file".format(args.config))
        with open(args.config) as f:
            request.config_yaml = f.read()
        request.config_source = args.config
    corrections = mapping.MapCorrections.load(args.corrections) if args.corrections else None
    progress = StageProgress(quiet=args.quiet)
    print("sylva map: {} -> {}".format(args.cloud, args.output), file=sys.stderr)
    profiled = mapping.profile_and_map_file(args.cloud, request, corrections, progress)
    print_setup(profiled, sys.stderr)
    summary = write_map_outputs(profiled.result, args.output, profiled.setup.config, source=os.path.abspath(args.cloud),
                                extra_summary=profiled_summary(profiled))
    cells = summary["cells"]
    print("sylva map: {} x {} cells at {} m, {} with elevation, {} repaired, {} obstacle; {:.2f} s; wrote {}".format(
        summary["map"]["cells_x"], summary["map"]["cells_y"], summary["map"]["resolution_m"], cells["with_elevation"],
        cells["repaired"], cells["obstacle"], summary["timings_s"]["pipeline_total"], args.output), file=sys.stderr)
    for warning in profiled.result.warnings:
        print("sylva map: warning: " + warning, file=sys.stderr)
    return 0


def register(subparsers):
    """Adds ``sylva map`` to the command's verbs (`subparsers`: the argparse sub-parsers of
    ``sylva``)."""
    p = subparsers.add_parser("map", help="build elevation, traversability and occupancy maps from a point cloud",
                              description="Writes elevation.tif, traversability.tif, occupancy.tif, PNG pictures, "
                                          "map.sylvamap and summary.json to the output folder. The parameters are "
                                          "chosen from the cloud (density, ground spacing, relief, airborne or "
                                          "ground-based geometry) and printed with their reasons.")
    p.add_argument("cloud", nargs="+", help="point cloud file (LAS 1.0-1.4, LAZ, PCD, PLY, XYZ/CSV); several files, "
                                            "folders or globs make a regional job (sylva.region)")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--resolution", type=float,
                   help="cell size in metres (default: 0.1, the paper's, for ground-based scans; 1 for airborne)")
    p.add_argument("--sensor", choices=("auto", "als", "mls", "tls"), default="auto",
                   help="airborne (als) or ground-based (mls, tls) scan; default: judged from the cloud")
    p.add_argument("--config", help="YAML with sections elevation / hole_filling / traversability / occupancy; "
                                    "the keys it names override the chosen values")
    p.add_argument("--corrections", help="GeoJSON of manual corrections (polygons marked traversable or not)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    region_cli.add_arguments(p)
    p.set_defaults(func=_run)
