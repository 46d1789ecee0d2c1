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

    scripts/record_benchmark.py docs/benchmarks/mapping.json [more records] [--build build]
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


def run(record_path, build, python, installed=False, measured_commit=None):
    record = json.loads(record_path.read_text(encoding="utf-8"))
    measured_at = measured_commit or commit()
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
        print("record_benchmark: {}: {}".format(record_path.name, " ".join(argv)), file=sys.stderr, flush=True)
        load_start = list(os.getloadavg())
        t0 = time.monotonic()
        p = subprocess.run(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
        elapsed = time.monotonic() - t0
        load_end = list(os.getloadavg())
        if p.returncode not in (0,) + tuple(record.get("accept_exit_codes", ())):
            raise SystemExit("record_benchmark: {} exited with {}".format(argv[0], p.returncode))
        text = out.read_text() if "{json}" in record["command"] else p.stdout
    try:
        result = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemExit("record_benchmark: {}: the command's output is not JSON ({})".format(record_path.name, exc))
    m = machine()
    m["load_average"] = {"start": [round(v, 2) for v in load_start], "end": [round(v, 2) for v in load_end]}
    record.update(commit=measured_at, machine=m, run_time_s=round(elapsed, 1), result=result)
    record_path.write_text(json.dumps(record, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    if record.get("figures"):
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
    args = ap.parse_args(argv)
    for path in args.records:
        run(path.resolve(), args.build, args.python, args.installed, args.commit)
    if not args.no_render:
        return render_benchmarks.main([])
    return 0


if __name__ == "__main__":
    sys.exit(main())
