"""The ``sylva`` command: one verb per job (map, sim, detect, plan, mission, ...)."""
import argparse
import sys


def _cmd_version(_args):
    import sylva

    print("sylva", sylva.__version__)
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="sylva", description="Autonomous precision harvesting SDK")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command")
    version = sub.add_parser("version", help="print the version")
    version.set_defaults(func=_cmd_version)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        return _cmd_version(args)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
