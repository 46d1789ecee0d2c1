"""Runs every benchmark executable in <build>/bench (and every tests/bench/bench_*.py) and
prints one JSON document {name: result}. Usage: run_benchmarks.py --build build [--only NAME]."""
import argparse
import json
import os
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default="build")
    parser.add_argument("--only", action="append", default=[], help="run only these benchmarks (by name)")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args()
    results = {}
    runs = []
    bench_dir = pathlib.Path(args.build) / "bench"
    if bench_dir.is_dir():
        runs += [(exe.name, [str(exe)]) for exe in sorted(bench_dir.iterdir()) if os.access(exe, os.X_OK)]
    runs += [(py.stem, [sys.executable, str(py)]) for py in sorted(HERE.glob("bench_*.py"))]
    for name, cmd in runs:
        if args.only and name not in args.only:
            continue
        print("running", name, file=sys.stderr, flush=True)
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            results[name] = {"error": proc.stderr.strip()[-2000:], "returncode": proc.returncode}
            continue
        try:
            results[name] = json.loads(proc.stdout)
        except json.JSONDecodeError:
            results[name] = {"error": "output is not JSON", "stdout": proc.stdout[-2000:]}
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        pathlib.Path(args.json).write_text(text + "\n")
    return 1 if any("error" in r for r in results.values() if isinstance(r, dict)) else 0


if __name__ == "__main__":
    sys.exit(main())
