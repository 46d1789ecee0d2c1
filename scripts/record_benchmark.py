#!/usr/bin/env python3
"""Runs the command of benchmark records and writes what it measured into them.

A record (docs/benchmarks/NAME.json, format in docs/benchmarks/README.md) says which
command to run and which numbers of its JSON output are the figures. This runs the command
from the repository root, with the build tree's Python package (``sylva ...`` runs as
``PYTHON -m sylva ...``; with --installed the package installed for PYTHON, and --commit
the commit it was installed from), and replaces the record's measured part: ``result`` (the
command's JSON: the file ``{json}`` in the command, else its standard output), ``commit``,
``machine`` (CPU, cores, memory, OS and the load average at the start and the end) and
``run_time_s``. Then it renders docs/benchmarks.md (scripts/render_benchmarks.py).
With --result it records the JSON a run of the command already wrote (a run on an idle
machine, say), with the commit and the load average that run had.

    scripts/record_benchmark.py docs/benchmarks/mapping.json [more records] [--build build]
    scripts/record_benchmark.py docs/benchmarks/laz.json --result OUT.json --commit 74cd470 \
        --load-average 1.18,4.28,9.60 1.16,3.80,9.15
"""
import argparse
import json
import os
import pathlib
import shlex
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import render_benchmarks  # noqa: E402


def machine():
    info = {"cores": os.cpu_count()}
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                info["memory_gb"] = round(int(line.split()[1]) / 1024 ** 2, 1)
                break
        for line in open("/etc/os-release"):
            if line.startswith("PRETTY_NAME="):
                info["os"] = line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    return info


def commit():
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    if rev.returncode != 0:
        return "unknown"
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "cpp", "bindings", "python",
                            "tests", "config"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return rev.stdout.strip() + ("+changes" if dirty else "")


def run(record, build, python, installed=False):
    """Runs the record's command: (its JSON output, load average at the start and the end, seconds)."""
    with tempfile.TemporaryDirectory(prefix="sylva_bench_") as tmp:
        out = pathlib.Path(tmp) / "result.json"
        argv = [a.replace("{json}", str(out)) for a in shlex.split(record["command"])]
        if argv[0] == "sylva":
            argv = [python, "-m", "sylva"] + argv[1:]
        elif argv[0].endswith(".py"):
            argv = [python] + argv
        argv = [str(ROOT / build / a[len("build/"):]) if a.startswith("build/") else a for a in argv]
        env = dict(os.environ)
        if installed:
            env.pop("PYTHONPATH", None)
        else:
            env["PYTHONPATH"] = str(ROOT / build / "python")
        print("record_benchmark: {}".format(" ".join(argv)), file=sys.stderr, flush=True)
        load_start = os.getloadavg()
        t0 = time.monotonic()
        p = subprocess.run(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
        elapsed = time.monotonic() - t0
        load_end = os.getloadavg()
        if p.returncode not in (0,) + tuple(record.get("accept_exit_codes", ())):
            raise SystemExit("record_benchmark: {} exited with {}".format(argv[0], p.returncode))
        return read_result(out if "{json}" in record["command"] else None, p.stdout), load_start, load_end, elapsed


def read_result(path, text=None):
    """The command's JSON: the file `path`, else `text`; SystemExit naming what is not JSON."""
    try:
        return json.loads(path.read_text(encoding="utf-8") if path else text)
    except OSError as exc:
        raise SystemExit("record_benchmark: {}: cannot be read ({})".format(path, exc.strerror))
    except json.JSONDecodeError as exc:
        raise SystemExit("record_benchmark: {}: not JSON ({})".format(path or "the command's output", exc))


def load_triple(text):
    """ "1.2,3.4,5.6" (1, 5 and 15 minutes) as three numbers; SystemExit otherwise."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise SystemExit("record_benchmark: --load-average: {!r} is not three numbers like 1.2,3.4,5.6".format(text))
    return values


def write(record_path, record, result, measured_at, load_start, load_end, elapsed=None):
    m = machine()
    m["load_average"] = {"start": [round(v, 2) for v in load_start], "end": [round(v, 2) for v in load_end]}
    record.update(commit=measured_at, machine=m, result=result)
    record.pop("run_time_s", None)
    if elapsed is not None:
        record["run_time_s"] = round(elapsed, 1)
    record_path.write_text(json.dumps(record, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    render_benchmarks.load_record(record_path)  # the figures' paths resolve in the new result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("records", nargs="+", type=pathlib.Path)
    ap.add_argument("--build", default="build", help="build tree (its python/ and bench/)")
    ap.add_argument("--python", default="/usr/bin/python3")
    ap.add_argument("--installed", action="store_true",
                    help="run the sylva package installed for --python (e.g. a venv's), not the build tree's")
    ap.add_argument("--commit", help="the commit of the code that runs, when it is not the checkout's "
                    "(e.g. --installed from a venv installed at another commit)")
    ap.add_argument("--no-render", action="store_true", help="do not rewrite docs/benchmarks.md")
    ap.add_argument("--result", type=pathlib.Path,
                    help="record this JSON, which the record's command wrote on this machine (at --commit, "
                    "with --load-average), instead of running the command; one record only")
    ap.add_argument("--load-average", nargs=2, metavar=("START", "END"),
                    help="with --result: the load average (1, 5, 15 min: 1.2,3.4,5.6) at the start and the end of that run")
    args = ap.parse_args(argv)
    if args.result:
        if len(args.records) != 1 or not args.commit or not args.load_average:
            ap.error("--result records one record and needs --commit and --load-average")
        path = args.records[0].resolve()
        write(path, json.loads(path.read_text(encoding="utf-8")), read_result(args.result), args.commit,
              load_triple(args.load_average[0]), load_triple(args.load_average[1]))
    else:
        for path in args.records:
            path = path.resolve()
            record = json.loads(path.read_text(encoding="utf-8"))
            measured_at = args.commit or commit()
            result, load_start, load_end, elapsed = run(record, args.build, args.python, args.installed)
            write(path, record, result, measured_at, load_start, load_end, elapsed)
    if not args.no_render:
        return render_benchmarks.main([])
    return 0


if __name__ == "__main__":
    sys.exit(main())
