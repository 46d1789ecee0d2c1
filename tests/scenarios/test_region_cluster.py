"""The regional job's Dask workers: its LocalCluster starts them without Dask's
MALLOC_TRIM_THRESHOLD_ (which made the tiles cost a quarter more CPU), with glibc's malloc
asking for huge pages, and without Dask's statistical profiler, a restarted worker too, and on
an existing cluster whose workers have the threshold the job says so."""
import io
import os
import signal
import time

import dask
import distributed
import pytest

from sylva.region import cluster as region_cluster

VAR = "MALLOC_TRIM_THRESHOLD_"


def worker_values(client):
    return sorted((client.run(lambda: os.environ.get(VAR)) or {}).values(), key=str)


def worker_settings(client):
    """Each worker's GLIBC_TUNABLES, whether its profiler is on, its tick and system-monitor
    intervals."""
    return sorted(client.run(lambda: (os.environ.get("GLIBC_TUNABLES"), dask.config.get("distributed.worker.profile.enabled"),
                                      dask.config.get("distributed.admin.tick.interval"),
                                      dask.config.get("distributed.admin.system-monitor.interval"))).values())


def test_the_jobs_workers_run_without_the_trim_threshold_also_after_a_restart():
    # A GLIBC_TUNABLES of this process is the user's and is inherited as it is.
    fast = (os.environ.get("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1"), False, "1s", "2s")
    with region_cluster.local_cluster(2, dashboard_address=":0") as cluster, distributed.Client(cluster) as c:
        assert worker_values(c) == [None, None]
        assert worker_settings(c) == [fast, fast]
        addr, pid = next(iter(c.run(os.getpid).items()))
        os.kill(pid, signal.SIGKILL)  # the nanny starts a new worker process
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            workers = c.scheduler_info()["workers"]
            if len(workers) == 2 and addr not in workers:
                break
            time.sleep(0.2)
        assert pid not in c.run(os.getpid).values()
        assert worker_values(c) == [None, None]
        assert worker_settings(c) == [fast, fast]
    assert VAR not in os.environ


def test_an_existing_cluster_whose_workers_have_it_is_named():
    # Dask's own LocalCluster: its nanny sets the variable in the workers it spawns.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        out = io.StringIO()
        with region_cluster.open_client(scheduler=cluster.scheduler_address, stream=out) as c:
            assert worker_values(c) == ["65536"]
        assert "1 of 1 workers have MALLOC_TRIM_THRESHOLD_ set" in out.getvalue(), out.getvalue()


def test_a_map_tile_holds_tbb_to_one_thread():
    """The mapper's traversability loops run in TBB's default arena, which takes every core:
    in a process that holds TBB first (as every map tile does) a map starts no TBB worker
    thread, where in a process that does not it starts one per further core."""
    import subprocess
    import sys

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: TBB starts no worker thread either way")
    script = """
import os, sys
import numpy as np
from sylva import core, mapping
from sylva.region import tbb_hold
def threads():
    return int([l for l in open("/proc/self/status") if l.startswith("Threads:")][0].split()[1])
if sys.argv[1] == "held":
    tbb_hold.hold_tbb_to_one_thread()
before = threads()
rng = np.random.default_rng(3)
pts = np.c_[rng.uniform(0, 6, 5000), rng.uniform(0, 6, 5000), rng.uniform(0, 0.2, 5000)]
cfg = mapping.MapPipelineConfig()
cfg.elevation.num_threads = 1
mapping.MapPipeline(cfg).run(core.PointCloud(pts))
print(threads() - before, len(os.sched_getaffinity(0)))
"""
    cores = len(os.sched_getaffinity(0))
    out = {}
    for mode in ("held", "free"):
        r = subprocess.run([sys.executable, "-c", script, mode], capture_output=True, text=True, check=True)
        out[mode] = [int(v) for v in r.stdout.split()]
    assert out["held"] == [0, cores], out  # no TBB thread, and the process is not left pinned
    assert out["free"][0] >= 1, out


def test_the_cluster_cost_script_measures_both_clusters(capsys):
    """scripts/bench_region_cluster.py: the CPU an idle LocalCluster costs, Dask's and the job's."""
    import importlib.util
    import json

    path = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "bench_region_cluster.py")
    spec = importlib.util.spec_from_file_location("bench_region_cluster", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--seconds", "1", "--workers", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    for name in ("dask_defaults", "job_cluster"):
        r = out[name]
        assert r["wall_s"] >= 1.0 and len(r["workers_cpu_per_s"]) == 1
        assert r["total_cpu_per_s"] == pytest.approx(r["client_cpu_per_s"] + sum(r["workers_cpu_per_s"]))


SURVEY_TILE = os.path.join(os.environ.get("SYLVA_REAL_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "..",
                                                                               "shared", "data", "real")),
                           "laz", "lasr_bcts_2.laz")


def tbb_max_concurrency():
    """The threads TBB's default arena of this process runs a loop on (oneTBB's
    this_task_arena::max_concurrency(), called through its C entry in libtbb)."""
    import ctypes

    lib = ctypes.CDLL("libtbb.so.12")
    return getattr(lib, "_ZN3tbb6detail2r115max_concurrencyEPKNS0_2d115task_arena_baseE")(None)


@pytest.mark.skipif(not os.path.exists(SURVEY_TILE), reason="the real airborne tile is missing")
@pytest.mark.parametrize("command", ["map", "detect"])
def test_a_scatter_job_holds_its_workers_tbb_to_one_thread(tmp_path, command):
    """In scatter mode a worker's first task reads a LAZ file (the reader runs in TBB) before
    any tile: the scatter task holds TBB first, so that after the job TBB runs its loops on
    one thread in the worker; a worker that did not hold runs them on every core (the control,
    on a second worker retired before the job)."""
    from sylva import region

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: TBB starts no worker thread either way")
    with region_cluster.local_cluster(2, dashboard_address=":0") as cluster, distributed.Client(cluster) as c:
        c.wait_for_workers(2)
        first, second = sorted(c.scheduler_info()["workers"])
        # The control: a worker whose TBB starts before any task of a job.
        assert c.submit(tbb_max_concurrency, pure=False, workers=[second]).result() == len(os.sched_getaffinity(0))
        c.retire_workers([second])
        if command == "map":
            summary = region.map_tiles([SURVEY_TILE], str(tmp_path / "map"), client=c, resolution_m=1.0,
                                       tile_size_m=100.0, quiet=True)
        else:
            summary = region.detect_tiles([SURVEY_TILE], str(tmp_path / "trees.csv"), client=c, quiet=True)
        assert summary["scatter"]["tiles_read"] == "scatter"
        assert c.submit(tbb_max_concurrency, pure=False, workers=[first]).result() == 1
