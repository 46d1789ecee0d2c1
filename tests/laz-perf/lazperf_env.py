"""laz-perf for sylva's LAZ tests and benchmark: installs the exact version locked in
package-lock.json (integrity-checked by npm) into a cache directory with ``npm ci`` on first
use, then runs laz_perf_decode.js under node. Keeping the install out of the source tree and
pinned by the lock file makes the check reproducible on a clean CI machine."""
import json
import os
import pathlib
import shutil
import subprocess

HERE = pathlib.Path(__file__).resolve().parent


class LazPerfUnavailable(RuntimeError):
    """node or npm is not installed."""


def default_cache_dir():
    build = os.environ.get("SYLVA_BUILD_DIR")
    if build:
        return pathlib.Path(build) / "laz-perf"
    return pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache")) / "sylva" / "laz-perf"


def ensure(cache_dir=None):
    """Returns the node_modules directory holding laz-perf, installing it if needed."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        raise LazPerfUnavailable("node and npm are needed to run laz-perf (apt-get install nodejs npm)")
    cache = (pathlib.Path(cache_dir) if cache_dir else default_cache_dir()).resolve()
    wanted = json.loads((HERE / "package-lock.json").read_text())["packages"]["node_modules/laz-perf"]["version"]
    installed = cache / "node_modules" / "laz-perf" / "package.json"
    if installed.is_file() and json.loads(installed.read_text()).get("version") == wanted:
        return cache / "node_modules"
    cache.mkdir(parents=True, exist_ok=True)
    for name in ("package.json", "package-lock.json"):
        shutil.copyfile(HERE / name, cache / name)
    proc = subprocess.run(["npm", "ci", "--ignore-scripts", "--no-audit", "--no-fund"], cwd=cache,
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError("npm ci of laz-perf {} in {} failed:\n{}".format(wanted, cache, proc.stderr[-2000:]))
    return cache / "node_modules"


def run(args, node_modules, timeout=600):
    """Runs laz_perf_decode.js with args; returns its JSON output."""
    env = dict(os.environ, LAZ_PERF_NODE_MODULES=str(node_modules))
    proc = subprocess.run(["node", str(HERE / "laz_perf_decode.js")] + [str(a) for a in args], env=env,
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError("laz-perf failed on {}: {}".format(args, proc.stderr[-2000:]))
    return json.loads(proc.stdout)
