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


SURVEY_TILE = os.path.join(os.environ.get("SYLVA_REAL_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "..",
                                                                               "shared", "data", "real")),
                           "laz", "lasr_bcts_2.laz")
MLS_LAS = os.path.join(os.path.dirname(SURVEY_TILE), "..", "spanner_mls_sparse.las")


@pytest.mark.skipif(not os.path.exists(SURVEY_TILE) or not os.path.exists(MLS_LAS),
                    reason="the real LAZ and LAS files are missing")
def test_a_tile_reads_and_maps_on_one_thread():
    """A regional tile's reads (scatter.read_box: the LAS reader's parallel decode, the LAZ
    reader's arena, at ReadOptions.threads 1) and its map (MapPipeline at num_threads 1, the
    traversability loops too) start no TBB worker thread; the same with every core (threads 0,
    num_threads 0) starts one per further core, so the test can fail."""
    import subprocess
    import sys

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: TBB starts no worker thread either way")
    script = """
import sys
import numpy as np
from sylva import core, io, mapping
from sylva.region import scatter
def threads():
    return int([l for l in open("/proc/self/status") if l.startswith("Threads:")][0].split()[1])
one = sys.argv[1] == "one"
scatter.READ_THREADS = 1 if one else 0
before = threads()
for path in sys.argv[2:]:
    info = io.PointCloudReader(path, read_attributes=False).info
    box = [info.min[0], info.min[1], info.max[0], info.max[1]]
    pts = scatter.read_box([path], box, [float(np.floor(info.min[0])), float(np.floor(info.min[1])), 0.0], info.point_count)
    cfg = mapping.MapPipelineConfig()
    cfg.elevation.resolution_m = 1.0
    cfg.elevation.num_threads = 1 if one else 0
    mapping.MapPipeline(cfg).run(core.PointCloud(pts[:200000]))
print(threads() - before)
"""
    out = {}
    for mode in ("one", "every"):
        r = subprocess.run([sys.executable, "-c", script, mode, SURVEY_TILE, MLS_LAS], capture_output=True, text=True,
                           check=True)
        out[mode] = int(r.stdout.split()[-1])
    assert out["one"] == 0, out
    assert out["every"] >= 1, out


def native_threads():
    """Threads of this process that Python did not start (TBB's workers are among them; the
    Dask worker's own threads are Python's)."""
    import threading

    python = {t.native_id for t in threading.enumerate()}
    return sum(1 for tid in os.listdir("/proc/self/task") if int(tid) not in python)


def warm_up():
    """What a worker loads before the job: sylva, its region tasks and numpy (whose BLAS starts
    its own threads at import), so that the job's count holds only what the job starts."""
    import numpy  # noqa: F401

    import sylva.region.map_job  # noqa: F401
    import sylva.region.detect_job  # noqa: F401
    return native_threads()


def read_on_every_core(path):
    """The control: a LAZ file read with ReadOptions.threads 0 (every core)."""
    from sylva import io

    io.read_point_cloud(path)
    return native_threads()


@pytest.mark.skipif(not os.path.exists(SURVEY_TILE), reason="the real airborne tile is missing")
def test_a_scatter_mode_map_job_and_a_detect_job_start_no_tbb_thread_in_their_worker(tmp_path):
    """The real jobs on the job's LocalCluster: a map job whose tiles read from a scatter of the
    file (scatter_file's LAZ reads, then the tiles' maps) and a detect job (its tiles' stand
    detection at threads 1) start no thread in their worker beside Python's; a LAZ read with
    every core starts one per further core in another worker (the control, retired before the
    jobs), so the test can fail."""
    from sylva import region

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: TBB starts no worker thread either way")
    with region_cluster.local_cluster(2, dashboard_address=":0") as cluster, distributed.Client(cluster) as c:
        c.wait_for_workers(2)
        first, second = sorted(c.scheduler_info()["workers"])
        for w in (first, second):  # each worker's task thread exists before the counts
            c.submit(warm_up, pure=False, workers=[w]).result()
        before = c.run(warm_up)
        control = c.submit(read_on_every_core, SURVEY_TILE, pure=False, workers=[second]).result()
        assert control >= before[second] + 1, (before, control)
        c.retire_workers([second])
        summary = region.map_tiles([SURVEY_TILE], str(tmp_path / "map"), client=c, resolution_m=1.0,
                                   tile_size_m=100.0, quiet=True)
        assert summary["scatter"]["tiles_read"] == "scatter" and summary["scatter"]["files"] == 1
        assert c.run(native_threads) == {first: before[first]}
        summary = region.detect_tiles([SURVEY_TILE], str(tmp_path / "trees.csv"), client=c, quiet=True)
        assert summary["tiles"]["processed_this_run"] >= 1 and summary["scatter"]["tiles_read"] in ("direct", "scatter")
        assert c.run(native_threads) == {first: before[first]}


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


