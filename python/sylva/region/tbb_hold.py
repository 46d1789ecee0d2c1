"""One thread of TBB per worker process: the tasks of a regional job are single-threaded and
the cluster runs one per worker thread, so TBB must not add threads of its own."""
import os
import threading

_TBB_HELD = []
_TBB_HOLD_LOCK = threading.Lock()


def hold_tbb_to_one_thread():
    """Holds this process's TBB to one thread before its first use: a tile runs single-
    threaded (one task per worker thread, one worker per core), but the mapper's traversability
    loops and the point readers (the LAS reader's parallel decode, the LAZ reader's arena) run
    in TBB's default arena, which takes every core the process may run on. TBB counts the cores
    once, when it starts, from the CPU affinity of the process's main thread; so that thread's
    and the calling thread's affinity are set to one core while a small map starts TBB, then
    restored (the worker is not pinned). Without it a
    1-worker job used a second core for part of every tile and two workers ran four threads on
    two cores. Every tile task of a job (scatter.scatter_file, map_job.map_tile, detect_job.detect_tile)
    calls it first, so that the first task of a worker, a restarted one included, holds TBB
    before anything else of sylva uses it. Once per process (a lock makes the other threads of
    a multi-threaded worker wait for it); no effect when TBB already ran in the process."""
    if _TBB_HELD:
        return
    with _TBB_HOLD_LOCK:
        if not _TBB_HELD:
            _start_tbb_on_one_core()
            _TBB_HELD.append(True)


def _start_tbb_on_one_core():
    """Starts TBB with a small map while this thread may run on one core only."""
    import numpy as np

    from .. import core, mapping

    # oneTBB reads the affinity of the process's main thread (sched_getaffinity of the pid),
    # and a task runs on a worker's executor thread: both are held while TBB starts.
    threads = (0, os.getpid())
    cpus = [os.sched_getaffinity(t) for t in threads]
    one = {min(cpus[0])}
    for t in threads:
        os.sched_setaffinity(t, one)
    try:
        cfg = mapping.MapPipelineConfig()
        cfg.elevation.num_threads = 1
        xy = np.linspace(0.0, 2.0, 400)
        mapping.MapPipeline(cfg).run(core.PointCloud(np.c_[xy, xy[::-1], np.zeros_like(xy)]))
    finally:
        for t, c in zip(threads, cpus):
            os.sched_setaffinity(t, c)
