"""Running a regional job's tiles on Dask distributed: the client (an existing cluster, or a
LocalCluster of one single-threaded worker process per core), the dashboard address, a
progress bar of tiles, retries, and an orderly stop on Ctrl-C."""
import contextlib
import copy
import logging
import os
import sys
import time

#: Attempts of a tile whose task raised (a worker that dies is handled by the scheduler,
#: which reruns its tasks elsewhere up to distributed.scheduler.allowed-failures times).
TASK_RETRIES = 2


class JobInterrupted(Exception):
    """Ctrl-C during a job: the finished tiles are in the manifest."""


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise OSError("sylva.region needs Dask distributed (Debian: apt-get install python3-distributed "
                      "python3-dask): {}".format(exc))
    return distributed


def dashboard_address(client):
    """The dashboard page that works here: Dask's plots need bokeh (not packaged in Debian
    12); without it the scheduler still serves its worker and task pages under /info."""
    link = client.dashboard_link
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return link.replace("/status", "/info/main/workers.html")
    return link


#: Environment variables Dask's nanny sets in the worker processes it spawns that slow the
#: tiles down. ``MALLOC_TRIM_THRESHOLD_`` (65536 in distributed.nanny.pre-spawn-environ) fixes
#: glibc's trim threshold, which also turns off its adaptive mmap threshold: every buffer
#: over 128 KiB is then mapped and unmapped anew, page faults included. Measured on a
#: 10.5 M-point tile at 0.1 m (airborne parameters): 16.1 s CPU without it, 20.3 s with it
#: (5.4 s of it system time).
SLOW_WORKER_ENVIRON = ("MALLOC_TRIM_THRESHOLD_",)


#: Environment the job's LocalCluster adds to its workers: glibc's malloc asks the kernel for
#: transparent huge pages (madvise) for the buffers it maps, a tile's points and the mapper's
#: grids, which are hundreds of MB each and in 4 KiB pages fault in page by page (286,000
#: faults for the copy of a 48.9 M-point tile into the mapper's cloud). A strip of the 200 m
#: benchmark survey cost 5 % less CPU with it (docs/region.md, "Dask"). Huge pages change how
#: memory is paged, not what is computed.
FAST_WORKER_ENVIRON = {"GLIBC_TUNABLES": "glibc.malloc.hugetlb=1"}

#: Dask settings of the job's LocalCluster. The worker's statistical profiler samples every
#: thread's stack a hundred times a second, every event loop checks its own health every
#: 20 ms and every process samples its CPU and memory every 0.5 s; a tile is one C++ call the
#: profiler cannot see into, and the cores are the tiles'. scripts/bench_region_cluster.py
#: measures what the cluster costs by itself. The dashboard keeps its task stream and
#: progress; its profile page stays empty.
QUIET_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                        "distributed.admin.system-monitor.interval": "2s"}


def worker_environ(pre_spawn_environ):
    """The environment the job's LocalCluster sets in the worker processes it spawns: Dask's
    `pre_spawn_environ` (distributed.nanny.pre-spawn-environ) without SLOW_WORKER_ENVIRON,
    plus FAST_WORKER_ENVIRON. A variable set in this process's own environment is the user's
    choice: the workers inherit it as it is."""
    environ = {k: v for k, v in pre_spawn_environ.items() if k not in SLOW_WORKER_ENVIRON}
    environ.update({k: v for k, v in FAST_WORKER_ENVIRON.items() if k not in os.environ})
    return environ


def local_cluster(workers, **kwargs):
    """A distributed.LocalCluster of `workers` single-threaded worker processes with the
    environment of worker_environ() (glibc's malloc tuned for large buffers) and
    QUIET_CLUSTER_CONFIG; `kwargs` go to LocalCluster (dashboard_address, silence_logs, ...)."""
    distributed = _import_distributed()
    import dask

    environ = worker_environ(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ, **QUIET_CLUSTER_CONFIG}):
        # The nannies keep the environment and this configuration (a copy: the one in force
        # reverts when the block ends) for every worker they start, a restart after a worker
        # died included.
        config = copy.deepcopy(dask.config.config)
        return distributed.LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, config=config,
                                        **kwargs)


def _warn_slow_worker_environ(client, stream):
    """Names the SLOW_WORKER_ENVIRON variables the workers of an existing cluster have."""
    try:
        found = client.run(lambda: sorted(k for k in SLOW_WORKER_ENVIRON if k in os.environ))
    except Exception:  # a worker that cannot answer is the scheduler's business, not a reason to stop
        return
    names = sorted({k for keys in found.values() for k in keys})
    if names:
        print("sylva region: note: {} of {} workers have {} set (Dask's nanny default), which costs the tiles about "
              "a quarter more CPU; start the workers with distributed.nanny.pre-spawn-environ without {}".format(
                  sum(1 for keys in found.values() if keys), len(found), ", ".join(names), ", ".join(names)),
              file=stream)


@contextlib.contextmanager
def open_client(client=None, scheduler=None, workers=None, stream=None):
    """Yields a distributed.Client: `client` as given, or connected to `scheduler`
    (tcp://HOST:PORT), or of a new LocalCluster with `workers` processes (default: one per
    core), one thread each. Prints the dashboard address to `stream`."""
    stream = stream or sys.stderr
    if client is not None:
        yield client
        return
    distributed = _import_distributed()
    if scheduler and workers:
        raise ValueError("give either --scheduler or --workers, not both")
    if scheduler:
        try:
            c = distributed.Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise OSError("cannot connect to the Dask scheduler {}: {}".format(scheduler, exc))
        try:
            print("sylva region: scheduler {}, {} workers; dashboard {}".format(
                scheduler, len(c.scheduler_info().get("workers", {})), dashboard_address(c)), file=stream)
            _warn_slow_worker_environ(c, stream)
            yield c
        finally:
            c.close()
        return
    n = int(workers) if workers else (os.cpu_count() or 1)
    if n < 1:
        raise ValueError("--workers must be >= 1, got {}".format(workers))
    cluster = local_cluster(n, dashboard_address=":8787", silence_logs=logging.ERROR)
    c = distributed.Client(cluster)
    try:
        print("sylva region: LocalCluster of {} worker process(es); dashboard {}".format(n, dashboard_address(c)),
              file=stream)
        yield c
    finally:
        c.close()
        cluster.close()


class ClientOnDemand:
    """The job's distributed.Client, opened by open_client() on the first get() (a rerun
    whose tiles are all recorded opens no cluster) and closed with close() or at the end of
    a ``with`` block."""

    def __init__(self, client=None, scheduler=None, workers=None, stream=None):
        self._args = (client, scheduler, workers, stream)
        self._stack = contextlib.ExitStack()
        self._client = None

    @property
    def is_open(self):
        """True once get() has opened (or been given) the client."""
        return self._client is not None

    def get(self):
        """The client, opened on the first call."""
        if self._client is None:
            self._client = self._stack.enter_context(open_client(*self._args))
        return self._client

    def close(self):
        """Closes a client (and LocalCluster) this object opened; a given client stays open."""
        self._client = None
        self._stack.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def worker_resources(client, wait_s=60.0):
    """(workers, the smallest memory limit of a worker in bytes) of the client's cluster. A
    cluster with no worker yet (a scheduler whose workers are still starting) is waited for
    up to `wait_s` seconds, then an OSError names the scheduler: the tile grid is laid out for
    the workers' memory, so it cannot be chosen without one. A worker without a limit counts
    its host's memory shared by that host's workers (a LocalCluster's own rule), this
    machine's when the scheduler does not report it."""
    info = client.scheduler_info().get("workers", {})
    if not info:
        try:
            client.wait_for_workers(1, timeout=wait_s)
        except Exception as exc:  # distributed raises TimeoutError (or its own subclass)
            raise OSError("no Dask worker joined the scheduler {} within {:g} s, so the tile grid cannot be "
                          "sized for the workers' memory: start workers (`dask worker {}`) or give --tile-size "
                          "({})".format(client.scheduler.address, wait_s, client.scheduler.address, exc))
        info = client.scheduler_info().get("workers", {})
    host = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    limits = [w.get("memory_limit") or 0 for w in info.values()]
    return len(info), min([v for v in limits if v > 0] or [host // len(info)])


class ProgressBar:
    """`tiles [#####-----] 12/40` on one line in a terminal, a line per tenth otherwise."""

    def __init__(self, total, skipped=0, stream=None, quiet=False, width=30):
        self.total, self.done, self.skipped = total, skipped, skipped
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.width = width
        self.t0 = time.monotonic()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_tenth = -1
        self.show()

    def advance(self):
        """Counts one more finished tile and redraws."""
        self.done += 1
        self.show()

    def show(self):
        """Draws the bar to the stream: in place on a terminal, else a line when another
        tenth of the tiles is done (and at the end); nothing when quiet or without tiles."""
        if self.quiet or self.total == 0:
            return
        frac = self.done / self.total
        tenth = int(frac * 10)
        if not self.tty and tenth == self._last_tenth and self.done != self.total:
            return
        self._last_tenth = tenth
        fill = int(round(frac * self.width))
        text = "  tiles [{}{}] {}/{}{} {:.0f} s".format("#" * fill, "-" * (self.width - fill), self.done, self.total,
                                                    " ({} from the manifest)".format(self.skipped)
                                                    if self.skipped else "", time.monotonic() - self.t0)
        self.stream.write(("\r" + text + ("\n" if self.done == self.total else "")) if self.tty else text + "\n")
        self.stream.flush()


def run_tasks(client, fn, tasks, on_result, progress, before=None):
    """Submits ``fn(task, *prerequisites)`` for every (key, task), calls on_result(key, result)
    as each finishes (in the client: the manifest is written there), advances `progress`.
    `before`: (fn0, {id: task0}) run first; a task waits for the ids in its "after" list.
    A task that fails after its retries raises its error; Ctrl-C cancels the rest and raises
    JobInterrupted. Returns {id: result} of the `before` tasks."""
    distributed = _import_distributed()
    first = {}
    if before:
        fn0, tasks0 = before
        for i, task in tasks0.items():
            first[i] = client.submit(fn0, task, key="sylva-region-{}-read-{}".format(task["job_key"], i),
                                     pure=False, retries=TASK_RETRIES, priority=0)
    futures = {}
    for key, task in tasks:
        deps = [first[i] for i in task.get("after", [])]
        # A tile whose inputs are ready runs before further `before` tasks: what those
        # produce for the tiles (the spills) is consumed as it comes instead of piling up.
        fut = client.submit(fn, task, *deps, key="sylva-region-{}-{}".format(task["job_key"], key), pure=False,
                            retries=TASK_RETRIES, priority=1)
        futures[fut] = key
    try:
        for fut in distributed.as_completed(list(futures)):
            key = futures[fut]
            if fut.status == "error":
                exc = fut.exception()
                raise type(exc)("tile {}: {}".format(key, exc)) if isinstance(exc, (OSError, ValueError)) else exc
            on_result(key, fut.result())
            fut.release()
            progress.advance()
        return {i: f.result() for i, f in first.items()}
    except KeyboardInterrupt:
        client.cancel(list(futures) + list(first.values()))
        raise JobInterrupted()
    finally:
        for fut in list(futures) + list(first.values()):
            fut.release()
