"""The regional job's Dask workers: its LocalCluster starts them without Dask's
MALLOC_TRIM_THRESHOLD_ (which made the tiles cost a quarter more CPU), a restarted worker
too, and on an existing cluster whose workers have it the job says so."""
import io
import os
import signal
import time

import distributed

from sylva.region import cluster as region_cluster

VAR = "MALLOC_TRIM_THRESHOLD_"


def worker_values(client):
    return sorted((client.run(lambda: os.environ.get(VAR)) or {}).values(), key=str)


def test_the_jobs_workers_run_without_the_trim_threshold_also_after_a_restart():
    with region_cluster.local_cluster(2, dashboard_address=":0") as cluster, distributed.Client(cluster) as c:
        assert worker_values(c) == [None, None]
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
    assert VAR not in os.environ


def test_an_existing_cluster_whose_workers_have_it_is_named():
    # Dask's own LocalCluster: its nanny sets the variable in the workers it spawns.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        out = io.StringIO()
        with region_cluster.open_client(scheduler=cluster.scheduler_address, stream=out) as c:
            assert worker_values(c) == ["65536"]
        assert "1 of 1 workers have MALLOC_TRIM_THRESHOLD_ set" in out.getvalue(), out.getvalue()
