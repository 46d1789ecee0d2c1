"""``sylva eval <what>``: evaluations that print and write figures (JSON).

Sub-verbs are discovered from the modules of ``sylva.evaluation`` that define
``register(subparsers)``; ``sylva eval all`` runs every one with its quick settings.
"""
import importlib
import json
import pkgutil
import sys

from .. import evaluation as _evaluation


def _evaluation_modules():
    for info in sorted(pkgutil.iter_modules(_evaluation.__path__), key=lambda i: i.name):
        module = importlib.import_module(_evaluation.__name__ + "." + info.name)
        if hasattr(module, "register"):
            yield info.name, module


def _run_all(args):
    results = {}
    parser, verbs = _build_eval_parser()
    # The registered verb names (a module may name its verb with a hyphen: real-mapping).
    for name in sorted(verbs.choices):
        sub_args = parser.parse_args([name, "--quick"])
        print("sylva eval: running", name, file=sys.stderr, flush=True)
        results[name] = sub_args.func(sub_args)
    text = json.dumps(results, indent=2, default=str)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


def _build_eval_parser():
    import argparse

    parser = argparse.ArgumentParser(prog="sylva eval")
    sub = parser.add_subparsers(dest="what", metavar="WHAT")
    for _name, module in _evaluation_modules():
        module.register(sub)
    return parser, sub


def register(subparsers):
    """Adds ``sylva eval`` to the command's verbs (`subparsers`: the argparse sub-parsers of
    ``sylva``): ``sylva eval all`` and the sub-verb of every module of sylva.evaluation that
    defines ``register``; ``sylva eval`` without a sub-verb prints its help and exits with 2."""
    parser = subparsers.add_parser("eval", help="run an evaluation and write its figures as JSON")
    sub = parser.add_subparsers(dest="what", metavar="WHAT")
    everything = sub.add_parser("all", help="every evaluation with its quick settings")
    everything.add_argument("--json", help="write all results to this file")
    everything.set_defaults(func=_run_all)
    for _name, module in _evaluation_modules():
        module.register(sub)
    parser.set_defaults(func=lambda _args: (parser.print_help(), 2)[1])
