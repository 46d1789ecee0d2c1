"""``sylva map FILE`` in one process with elevation.num_threads 1 (its --config YAML) reads on
that one thread too: the profile's pass (the file's first read, made before the map's config
is chosen) and the map's own read of the file open their readers with the request's thread
count, so neither a LAZ file (profiled once, its points kept) nor a LAS file (read again for
the map) starts a TBB worker thread; with every core they start one per further core, so the
test can fail. The test counts the process's threads, not time."""
import os
import subprocess
import sys

import pytest

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")
LAZ = os.path.join(REAL, "laz", "lasr_bcts_2.laz")   # airborne tile, 0.89 M points
LAS = os.path.join(REAL, "lidr_topography.las")      # airborne, 73 k points

SCRIPT = """
import sys
from sylva import mapping
def threads():
    return int([l for l in open("/proc/self/status") if l.startswith("Threads:")][0].split()[1])
request = mapping.ProfileAndMapRequest()
request.setup = mapping.MapSetupRequest("auto", 2.0)
request.config_yaml = "elevation:\\n  num_threads: {}\\n".format(sys.argv[1])
before = threads()
profiled = mapping.profile_and_map_file(sys.argv[2], request)
assert profiled.setup.config.elevation.num_threads == int(sys.argv[1])
print(threads() - before)
"""


@pytest.mark.parametrize("cloud", [LAZ, LAS], ids=["laz", "las"])
def test_a_map_of_one_file_with_one_thread_reads_on_that_thread(cloud):
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: TBB starts no worker thread either way")
    started = {}
    for n in (1, 0):
        r = subprocess.run([sys.executable, "-c", SCRIPT, str(n), cloud], capture_output=True, text=True, check=True)
        started[n] = int(r.stdout.split()[-1])
    assert started[1] == 0, started
    assert started[0] >= 1, started
