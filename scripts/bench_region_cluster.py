"""The CPU a LocalCluster costs by itself: two workers each running a task that sleeps
(--seconds), the scheduler, the nannies and the client in this process, with Dask's own
settings (distributed.LocalCluster) and with the regional job's (cluster.local_cluster:
QUIET_CLUSTER_CONFIG, worker_environ). Prints JSON: CPU seconds per second of wall time,
this process and the workers, for each. docs/region.md ("Dask") quotes these figures.

Usage: bench_region_cluster.py [--seconds 20] [--workers 2]
"""
import argparse
import json
import os
import resource
import sys
import time


def _sleep(seconds):
    time.sleep(seconds)
    return os.getpid()


def _cpu(pid):
    with open("/proc/{}/stat".format(pid)) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def _self_cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def measure(make_cluster, workers, seconds):
    """CPU per second of this process (scheduler, nannies, client) and of the workers while
    every worker sleeps in a task for `seconds`."""
    import distributed

    with make_cluster(workers) as cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(workers)
        pids = list(client.run(os.getpid).values())
        time.sleep(1.0)  # the workers' start-up is not the figure
        w0, c0, t0 = [_cpu(p) for p in pids], _self_cpu(), time.monotonic()
        client.gather([client.submit(_sleep, seconds, pure=False) for _ in range(workers)])
        wall = time.monotonic() - t0
        w1, c1 = [_cpu(p) for p in pids], _self_cpu()
    return {"wall_s": wall, "client_cpu_per_s": (c1 - c0) / wall,
            "workers_cpu_per_s": [(b - a) / wall for a, b in zip(w0, w1)],
            "total_cpu_per_s": (c1 - c0 + sum(w1) - sum(w0)) / wall}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    import distributed

    from sylva.region import cluster as region_cluster

    def dask_default(n):
        return distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")

    def job(n):
        return region_cluster.local_cluster(n, dashboard_address=":0")

    out = {"seconds": a.seconds, "workers": a.workers, "dask_defaults": measure(dask_default, a.workers, a.seconds),
           "job_cluster": measure(job, a.workers, a.seconds), "loadavg": os.getloadavg()}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
