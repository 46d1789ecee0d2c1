"""``sylva eval real-mapping``: the real-file cases of ``sylva eval mapping`` (the labelled
TLS/MLS plots, their steep and normalised forms, the airborne files against their class 2),
with ``sylva map``'s own defaults: nothing is set per file but the cell size a user passes
for airborne data."""
import os

REAL_POOLS = ("real", "real_steep", "real_normalised", "als")


def real_data_dir():
    """The folder of the real public scans: $SYLVA_REAL_DATA_DIR when it is a folder, else
    shared/data/real beside the repository (from the source tree or from the working
    directory's parent); None when there is none (the real cases are then left out, with a
    message)."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.environ.get("SYLVA_REAL_DATA_DIR", ""),
                  os.path.join(here, "..", "..", "..", "..", "shared", "data", "real"),
                  os.path.join(os.getcwd(), "..", "shared", "data", "real")]
    for c in candidates:
        if c and os.path.isdir(c):
            return os.path.abspath(c)
    return None


def register(subparsers):
    """Adds ``sylva eval real-mapping`` to the evaluation sub-verbs (`subparsers`): the pools
    of REAL_POOLS, mapping only."""
    from . import three_sources

    p = subparsers.add_parser("real-mapping", help="sylva map on the real public scans (labelled plots, airborne)")
    three_sources.add_arguments(p)
    p.set_defaults(func=lambda args: three_sources.run_from_args(args, ("mapping",), list(REAL_POOLS)))
