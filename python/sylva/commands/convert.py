"""``sylva convert IN OUT [--format las|laz|pcd|ply|xyz|csv]``: any readable point cloud to any
writable one. LAS and LAZ convert into each other record for record (every field of every
point, extra bytes, VLRs and EVLRs kept); other pairs keep the attributes both formats hold
(xyz, intensity, classification, return number, GPS time)."""
import os
import sys
import time

from .. import io as sio

_FORMATS = {"las": sio.CloudFormat.LAS, "laz": sio.CloudFormat.LAZ, "pcd": sio.CloudFormat.PCD,
            "ply": sio.CloudFormat.PLY, "xyz": sio.CloudFormat.XYZ, "csv": sio.CloudFormat.CSV}


class _Progress:
    """Prints points done / total at most twice a second (and the final count)."""

    def __init__(self, quiet):
        self.quiet = quiet
        self.last = 0.0
        self.start = time.monotonic()

    def __call__(self, done, total):
        now = time.monotonic()
        if self.quiet or (now - self.last < 0.5 and done != total):
            return
        self.last = now
        if total:
            print("sylva convert: {:,} / {:,} points ({:.0f} %)".format(done, total, 100.0 * done / total),
                  file=sys.stderr, flush=True)
        else:
            print("sylva convert: {:,} points".format(done), file=sys.stderr, flush=True)


def _box(text):
    parts = [float(v) for v in text.split(",")]
    if len(parts) != 4:
        raise ValueError("--xy-box wants MIN_X,MIN_Y,MAX_X,MAX_Y, got {!r}".format(text))
    return tuple(parts)


def _run(args):
    if not os.path.isfile(args.input):
        raise OSError("{}: no such file".format(args.input))
    fmt = _FORMATS[args.format] if args.format else None
    progress = _Progress(args.quiet)
    report = sio.convert_point_cloud(args.input, args.output, format=fmt,
                                     xy_box=_box(args.xy_box) if args.xy_box else None, threads=args.threads,
                                     las_point_format=args.las_point_format, laz_chunk_size=args.laz_chunk_size,
                                     progress=progress)
    how = "records copied unchanged" if report.record_copy else "through a point cloud"
    print("sylva convert: {} ({}) -> {} ({}): {:,} of {:,} points written, {}; {:.2f} s".format(
        args.input, sio.format_name(report.input_format), args.output, sio.format_name(report.output_format),
        report.points_written, report.points_read, how, time.monotonic() - progress.start), file=sys.stderr)
    if report.points_written == 0:
        print("sylva convert: no point was written{} - check the input and --xy-box".format(
            " (every point lies outside --xy-box)" if args.xy_box else ""), file=sys.stderr)
    return 0


def register(subparsers):
    """Adds ``sylva convert`` to the command's verbs."""
    p = subparsers.add_parser("convert", help="convert a point cloud file (LAS, LAZ, PCD, PLY, XYZ/CSV)",
                              description="Converts IN to OUT; the output format comes from OUT's extension "
                                          "unless --format is given. LAS <-> LAZ keeps every point record "
                                          "bit for bit.")
    p.add_argument("input", help="point cloud to read (format detected from its content)")
    p.add_argument("output", help="file to write")
    p.add_argument("--format", choices=sorted(_FORMATS), help="output format (default: from OUT's extension)")
    p.add_argument("--xy-box", help="keep only points with MIN_X <= x <= MAX_X and MIN_Y <= y <= MAX_Y "
                                    "(absolute coordinates), as MIN_X,MIN_Y,MAX_X,MAX_Y")
    p.add_argument("--threads", type=int, help="decoding threads (default: all cores)")
    p.add_argument("--las-point-format", type=int,
                   help="LAS point format when a non-LAS cloud is written as LAS/LAZ (default 1)")
    p.add_argument("--laz-chunk-size", type=int, help="points per LAZ chunk (default 50000, LASzip's)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_run)
