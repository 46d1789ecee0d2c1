"""``sylva map CLOUD -o DIR``: point cloud -> elevation, traversability and occupancy maps.

The parameters come from the cloud itself (sylva.mapping.profile_and_map_file: its density,
ground spacing, relief and scan geometry); ``--sensor`` and ``--resolution`` override the
guesses and ``--config`` any parameter. What was chosen and why is printed and written to
summary.json, and so is every warning about an empty or mostly unknown map."""
import os
import sys

from .. import mapping
from ..mapping_job import StageProgress, file_map_request, print_setup, profiled_summary, write_map_outputs
from ..region import cli as region_cli


def _run(args):
    if region_cli.wants_region(args, args.cloud):
        return region_cli.run_map(args, args.cloud)
    map_file(args.cloud[0], args.output, sensor=args.sensor, resolution_m=args.resolution, config_path=args.config,
             corrections_path=args.corrections, quiet=args.quiet)
    return 0


def map_file(cloud, output, sensor="auto", resolution_m=None, config_path=None, corrections_path=None, quiet=False,
             source_bytes=None):
    """``sylva map CLOUD -o OUTPUT`` of one file: the maps of `cloud` with the parameters chosen
    from it (`sensor`, `resolution_m` (None: chosen), the YAML `config_path` and the GeoJSON
    `corrections_path` as the options of the same names), written to the folder `output`,
    with progress and the choices on stderr (none of the progress when `quiet`). The summary
    records the cloud's bytes: `source_bytes` (mapping_job.file_bytes_record of `cloud`) when
    the caller has them, else they are read here. Returns the summary; OSError for a missing
    file, ValueError for a bad resolution."""
    if not os.path.isfile(cloud):
        raise OSError("{}: no such file".format(cloud))
    request = file_map_request(sensor, resolution_m, config_path)
    corrections = mapping.MapCorrections.load(corrections_path) if corrections_path else None
    progress = StageProgress(quiet=quiet)
    print("sylva map: {} -> {}".format(cloud, output), file=sys.stderr)
    profiled = mapping.profile_and_map_file(cloud, request, corrections, progress)
    print_setup(profiled, sys.stderr)
    summary = write_map_outputs(profiled.result, output, profiled.setup.config, source=os.path.abspath(cloud),
                                extra_summary=profiled_summary(profiled), source_bytes=source_bytes)
    cells = summary["cells"]
    print("sylva map: {} x {} cells at {} m, {} with elevation, {} repaired, {} obstacle; {:.2f} s; wrote {}".format(
        summary["map"]["cells_x"], summary["map"]["cells_y"], summary["map"]["resolution_m"], cells["with_elevation"],
        cells["repaired"], cells["obstacle"], summary["timings_s"]["pipeline_total"], output), file=sys.stderr)
    for warning in profiled.result.warnings:
        print("sylva map: warning: " + warning, file=sys.stderr)
    return summary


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
