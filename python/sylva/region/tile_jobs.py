"""What a regional map and a regional inventory share: the scatter of the files to the tiles
still to do, the tile tasks on the cluster, the manifest as tiles finish, Ctrl-C, and the
figures of the workers."""
import os
import resource
import shutil

from . import cluster as region_cluster
from .scatter import SPILL_DIR, plan_reads, scatter_file


def peak_rss_bytes():
    """Peak resident memory of this worker process so far, in bytes (Linux reports
    ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def cpu_s():
    """CPU time of this worker process, every thread (user + system)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def run_region_tiles(index, grid, manifest, out_dir, unfinished, tile_fn, tile_task, clients, stream, quiet, total,
                     command):
    """Scatters the files the tiles `unfinished` overlap (one task per file) and runs
    tile_fn(task) for each tile once its files are scattered, with task = tile_task(tile)
    plus the keys every tile task has, on the client of `clients` (cluster.ClientOnDemand:
    opened only when there are tiles to do). Records each finished tile in `manifest` and removes
    its spills. The tiles read their points straight from the files or from spills of a
    scatter, whichever costs less (scatter.plan_reads). Returns (how the tiles read:
    "direct" or "scatter", {file index: scatter figures}). JobInterrupted on Ctrl-C, naming the
    tiles done and what to rerun (`command`: "map", "detect")."""
    origin = index.origin
    file_index = {f.path: i for i, f in enumerate(index.files)}
    out_abs = os.path.abspath(out_dir)
    boxes = [grid.read_box(t.halo) for t in unfinished]
    overlapping = [[file_index[f.path] for f in index.overlapping(lo, hi)] for lo, hi in boxes]
    reads = plan_reads(index.files, overlapping)
    tasks, scatter = [], {}
    for t, (lo, hi), files in zip(unfinished, boxes, overlapping):
        if reads == "scatter":
            for i in files:
                scatter.setdefault(i, {"path": index.files[i].path, "file_index": i, "job_key": manifest.key,
                                       "out_dir": out_abs, "origin": origin.tolist(), "grid": grid.to_dict(),
                                       "tiles": []})["tiles"].append(t.key)
        task = tile_task(t)
        task.update({"key": t.key, "tx": t.tx, "ty": t.ty, "job_key": manifest.key, "out_dir": out_abs,
                     "file_indices": files, "after": files if reads == "scatter" else [], "origin": origin.tolist(),
                     "reads": reads, "paths": [index.files[i].path for i in files],
                     "points_max": sum(index.files[i].points for i in files),
                     "read_box": [float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])]})
        tasks.append((t.key, task))

    def on_result(key, entry):
        manifest.record(key, entry)
        shutil.rmtree(os.path.join(out_dir, SPILL_DIR, key), ignore_errors=True)

    scattered = {}
    if tasks:
        c = clients.get()
        progress = region_cluster.ProgressBar(total, skipped=total - len(unfinished), stream=stream, quiet=quiet)
        try:
            # Files in tile order (row by row), so that tiles complete as the scatter advances.
            order = sorted(scatter, key=lambda i: (index.files[i].min[1], index.files[i].min[0], i))
            scattered = region_cluster.run_tasks(c, tile_fn, tasks, on_result, progress,
                                                 before=(scatter_file, {i: scatter[i] for i in order})
                                                 if scatter else None)
        except region_cluster.JobInterrupted:
            done = sum(1 for t in grid.tiles() if manifest.done(t.key, out_dir))
            raise region_cluster.JobInterrupted(
                "interrupted: {} of {} tiles are done and recorded in {}; run the same command again to "
                "{} the rest".format(done, total, manifest.tiles_path, command))
    shutil.rmtree(os.path.join(out_dir, SPILL_DIR), ignore_errors=True)
    return reads if tasks else None, scattered


def scatter_summary(reads, scattered):
    """The job summary's ``scatter`` entry: how the tiles read their points (`reads`:
    "direct", "scatter", or None when no tile ran) and, over the scatter tasks `scattered`
    ({file index: scatter_file() figures}), the files, points read, CPU and wall seconds,
    and the CPU seconds per worker process."""
    per_worker = {}
    for r in scattered.values():
        key = str(r.get("worker_pid"))
        per_worker[key] = per_worker.get(key, 0.0) + r["cpu_s"]
    return {"tiles_read": reads, "files": len(scattered), "points_read": sum(r["points_read"] for r in scattered.values()),
            "cpu_s": sum(r["cpu_s"] for r in scattered.values()),
            "time_s": sum(r["time_s"] for r in scattered.values()), "cpu_s_per_worker": per_worker}


def workers_summary(entries):
    """Tiles and peak memory per worker process, from the tiles' manifest entries."""
    workers = {}
    for e in entries:
        w = workers.setdefault(str(e.get("worker_pid")), {"tiles": 0, "peak_rss_bytes": 0})
        w["tiles"] += 1
        w["peak_rss_bytes"] = max(w["peak_rss_bytes"], e["peak_rss_bytes"])
    return workers


def gather_warnings(manifest, tiles, total, command, stream):
    """The tiles' own warnings, each with the tiles it concerns, the most frequent printed."""
    found = {}
    for t in tiles:
        for w in manifest.tiles[t.key].get("warnings", []):
            found.setdefault(w, []).append(t.key)
    out = [{"warning": w, "tiles": keys} for w, keys in sorted(found.items(), key=lambda i: -len(i[1]))]
    for item in out[:5]:
        print("sylva {}: warning ({} of {} tiles, e.g. {}): {}".format(command, len(item["tiles"]), total,
                                                                       item["tiles"][0], item["warning"]), file=stream)
    return out


def print_job_setup(command, setup, index, stream, quiet):
    """How the parameters were chosen (the sample file's profile and the choices), and the
    files skipped for holding no point."""
    if not quiet and setup.get("sample_file"):
        print("sylva {}: parameters chosen once for the region from {}".format(command, setup["sample_file"]),
              file=stream)
        for line in setup["evidence"]:
            print("  profile: {}".format(line), file=stream)
        for line in setup["choices"]:
            print("  chosen:  {}".format(line), file=stream)
    if index.empty_files:
        print("sylva {}: skipped files without points: {}".format(command, ", ".join(index.empty_files)), file=stream)
