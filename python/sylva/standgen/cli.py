"""``sylva sim standgen -o DIR``: a stand of the independent stand model with its ground truth."""
import sys
import time


def _numbers(text, n, what):
    parts = [p for p in text.replace("x", ",").split(",") if p.strip()]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError("{} must be {} comma-separated numbers, got '{}'".format(what, n, text))
    if n == 2 and len(values) == 1:
        values *= 2
    if len(values) != n:
        raise ValueError("{} must be {} comma-separated numbers, got '{}'".format(what, n, text))
    return values


def config_from_args(args):
    """The StandConfig of ``sylva sim standgen``'s parsed arguments `args` (argparse.Namespace
    of add_standgen_parser()): the file of ``--config`` (YAML or JSON) or the defaults, with
    each option given on the command line over it. ``--size`` takes X,Y in metres (one
    number: a square), ``--origin`` X,Y,Z in metres (added to the local coordinates).

    Raises ValueError naming the option for ``--size`` or ``--origin`` that is not the
    right count of numbers, and the ValueError of StandConfig.validate() (naming the field)
    for a value out of its range; StandConfig.load()'s errors for a bad ``--config`` file.
    """
    from .config import StandConfig

    c = StandConfig.load(args.config) if args.config else StandConfig()
    if args.seed is not None:
        c.seed = args.seed
    if args.size is not None:
        c.size_x_m, c.size_y_m = _numbers(args.size, 2, "--size")
    for flag, field in (("trees_per_ha", "trees_per_ha"), ("conifer_share", "conifer_share"), ("heights", "heights")):
        v = getattr(args, flag)
        if v is not None:
            setattr(c, field, v)
    if args.origin is not None:
        c.origin = tuple(_numbers(args.origin, 3, "--origin"))
    if args.slope is not None:
        c.terrain.slope_percent = args.slope
    if args.sensor is not None:
        c.sensor.preset = args.sensor
    for flag, field in (("points_per_m2", "points_per_m2"), ("range_noise", "range_noise_m"),
                        ("partial_share", "partial_visibility_share")):
        v = getattr(args, flag)
        if v is not None:
            setattr(c.sensor, field, v)
    c.validate()
    return c


def _run(args):
    from .generator import generate

    config = config_from_args(args)
    t0 = time.monotonic()
    say = lambda m: print("sylva sim standgen: " + m, file=sys.stderr, flush=True)  # noqa: E731
    say("{:.0f} x {:.0f} m, {:.0f} trees/ha, {} scan, slope {:.0f} %, heights {} (seed {})".format(
        config.size_x_m, config.size_y_m, config.trees_per_ha, config.sensor.preset, config.terrain.slope_percent,
        config.heights, config.seed))
    stand = generate(config)
    t1 = time.monotonic()
    paths = stand.write(args.output, las_classes=args.las_classes, grid_resolution_m=args.grid_resolution)
    say("{:,} points, {} stems, {} saplings ({:.1f} s); wrote {} in {:.1f} s".format(
        len(stand.xyz), len(stand.stems), len(stand.clutter["saplings"]), t1 - t0, args.output,
        time.monotonic() - t1))
    say("files: " + ", ".join(sorted(p.rsplit("/", 1)[-1] for p in paths.values())))
    return 0


def add_standgen_parser(sub):
    """Adds the ``standgen`` command to `sub` (the subparsers of ``sylva sim``) and returns
    its parser; the command generates a stand and writes its folder (Stand.write())."""
    p = sub.add_parser("standgen", help="independent stand model: cloud.las + ground truth (no ray casting)",
                       description="A seeded stand of the independent stand model (sylva.standgen; "
                                   "docs/stand_models.md): cloud.las, ground_truth.json, stems.csv, terrain.asc, "
                                   "points_truth.npz, stand.yaml.")
    p.add_argument("-o", "--output", required=True, help="output folder (created)")
    p.add_argument("--config", help="StandConfig YAML or JSON (options below override it)")
    p.add_argument("--seed", type=int, help="random seed (default 1)")
    p.add_argument("--size", help="stand size X,Y in metres (default 60,60)")
    p.add_argument("--trees-per-ha", type=float, help="stems >= the inventory threshold per ha (default 830)")
    p.add_argument("--conifer-share", type=float, help="share of conifers (default 0.6)")
    p.add_argument("--slope", type=float, help="terrain slope in percent (default 12)")
    p.add_argument("--sensor", choices=["mls", "tls"], help="scan preset: sparse mobile (default) or dense terrestrial")
    p.add_argument("--points-per-m2", type=float, help="surface sampling density near the ground (preset's)")
    p.add_argument("--range-noise", type=float, help="point noise sigma in metres (preset's)")
    p.add_argument("--partial-share", type=float, help="share of stems with a sector never seen (preset's)")
    p.add_argument("--heights", choices=["absolute", "normalised"], help="z absolute (default) or above the terrain")
    p.add_argument("--origin", help="X,Y,Z added to the coordinates (default 2600000,1200000,500)")
    p.add_argument("--las-classes", choices=["none", "asprs"], default="none",
                   help="write ASPRS classes into the LAS (default none: unclassified, as a raw scan)")
    p.add_argument("--grid-resolution", type=float, default=0.25, help="cell size of terrain.asc (m)")
    p.set_defaults(func=_run)
    return p
