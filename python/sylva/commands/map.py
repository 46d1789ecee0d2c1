"""``sylva map CLOUD -o DIR``: point cloud -> elevation, traversability and occupancy maps."""
import os
import sys

from .. import mapping
from ..mapping_job import StageProgress, load_pipeline_config, write_map_outputs


def _run(args):
    if not os.path.isfile(args.cloud):
        raise OSError("{}: no such file".format(args.cloud))
    config = load_pipeline_config(args.config, args.resolution)
    corrections = mapping.MapCorrections.load(args.corrections) if args.corrections else None
    progress = StageProgress(quiet=args.quiet)
    print("sylva map: {} -> {} ({} m cells)".format(args.cloud, args.output, config.elevation.resolution_m),
          file=sys.stderr)
    result = mapping.MapPipeline(config).run_from_file(args.cloud, corrections, progress)
    summary = write_map_outputs(result, args.output, config, source=os.path.abspath(args.cloud))
    cells = summary["cells"]
    print("sylva map: {} x {} cells, {} with elevation, {} repaired, {} obstacle; {:.2f} s; wrote {}".format(
        summary["map"]["cells_x"], summary["map"]["cells_y"], cells["with_elevation"], cells["repaired"],
        cells["obstacle"], summary["timings_s"]["pipeline_total"], args.output), file=sys.stderr)
    return 0


def register(subparsers):
    p = subparsers.add_parser("map", help="build elevation, traversability and occupancy maps from a point cloud",
                              description="Writes elevation.tif, traversability.tif, occupancy.tif, PNG pictures, "
                                          "map.sylvamap and summary.json to the output folder.")
    p.add_argument("cloud", help="point cloud file (LAS 1.0-1.4, PCD, PLY, XYZ/CSV)")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--resolution", type=float, help="cell size in metres (default 0.1, the paper's)")
    p.add_argument("--config", help="YAML with sections elevation / traversability / occupancy")
    p.add_argument("--corrections", help="GeoJSON of manual corrections (polygons marked traversable or not)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_run)
