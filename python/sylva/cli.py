"""The ``sylva`` command: one verb per job (map, sim, detect, plan, mission, ...).

Each verb lives in ``sylva/commands/<verb>.py`` and registers itself; see
``sylva/commands/__init__.py``.
"""
import argparse
import importlib
import pkgutil
import sys

from . import commands as _commands


def _cmd_version(_args):
    import sylva

    print("sylva", sylva.__version__)
    return 0


def build_parser():
    """The ``sylva`` argument parser with every verb: ``version`` and one sub-parser per module
    of sylva.commands (each module's ``register(subparsers)``, in the order of the module
    names). Returns the argparse.ArgumentParser; parsing sets ``args.func`` to the verb's
    function."""
    parser = argparse.ArgumentParser(prog="sylva", description="Autonomous precision harvesting SDK")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    version = sub.add_parser("version", help="print the version")
    version.set_defaults(func=_cmd_version)
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda i: i.name):
        module = importlib.import_module(_commands.__name__ + "." + info.name)
        module.register(sub)
    return parser


def main(argv=None):
    """Runs ``sylva`` on `argv` (a list of strings; None: sys.argv[1:]) and returns the exit
    code: 0 on success (an evaluation returning its figures counts as success), the verb's
    own code when it returns an int, 1 when the verb raised ValueError or OSError (bad input:
    the message goes to stderr as ``sylva VERB: error: ...``, no traceback), 2 without a verb
    (the help is printed). argparse itself exits with 2 on an unknown option."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        return _cmd_version(args)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
        # Evaluations return their figures (a dict); that is success.
        return result if isinstance(result, int) else 0
    except (ValueError, OSError) as exc:
        # Bad input: a clear one-line message, not a traceback.
        print("sylva {}: error: {}".format(args.command, exc), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
