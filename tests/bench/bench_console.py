"""Benchmark of the operator's console (prints JSON; run by `make bench`, never a test):

- map_display: a 1400 x 1300-cell map (the paper's forest map has that many cells at 0.1 m)
  opened in headless Chromium: milliseconds from navigation start until every visible layer
  picture is loaded and the trees are drawn (the page's `readyAt`), first load and reloads.
  The map is the real airborne scan lidr_topography.las mapped by `sylva map` at 0.2 m and
  cut to 280 x 260 m, with 2548 trees (the paper's 0.14 trees/m^2 on 140 x 130 m) at
  seeded random positions.
- live_view: server-sent-event messages and distinct machine states per second a client
  receives during a mission.
- mission_compute: the mission's computing per tree (planning, detection, control: the
  HarvestMission ticks' wall time without physics and LiDAR simulation) on the default demo
  stand (two trees of the demo's selection), run in the console's mission process without
  the console's hook (reference), with the console serving one live stream, and with 20
  clients polling the state at 10 Hz for 60 s (failed requests and latencies reported).

Wall-clock figures on a shared machine are noisy: each mission run's computing is the mean
over its trees; compare the three runs of one invocation.
"""
import http.client
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse

import numpy as np

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--window-size=1400,900"]


def log(msg):
    print("bench_console: " + msg, file=sys.stderr, flush=True)


class Server:
    def __init__(self, folder, *extra):
        cmd = [sys.executable, "-m", "sylva", "console", "--map", folder, "--port", "0"] + list(extra)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self.url = None
        t_end = time.monotonic() + 300
        while self.url is None:
            line = self.proc.stdout.readline()
            if line.startswith("http://"):
                self.url = line.strip()
            elif not line and self.proc.poll() is not None:
                raise RuntimeError("sylva console ended")
            if time.monotonic() > t_end:
                raise TimeoutError("no URL from sylva console")
        parts = urllib.parse.urlsplit(self.url)
        self.host, self.port = parts.hostname, parts.port

    def request(self, method, path, body=None):
        conn = http.client.HTTPConnection(self.host, self.port, timeout=30)
        conn.request(method, path, body=None if body is None else json.dumps(body),
                     headers={"Content-Type": "application/json"})
        r = conn.getresponse()
        data = r.read()
        conn.close()
        return r.status, data

    def json(self, method, path, body=None):
        status, data = self.request(method, path, body)
        if status != 200:
            raise RuntimeError("{} {}: {} {}".format(method, path, status, data[:300]))
        return json.loads(data)

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for f in CHROMIUM_FLAGS:
        options.add_argument(f)
    options.add_argument("--user-data-dir=" + tempfile.mkdtemp(prefix="sylva-bench-chromium-"))
    options.binary_location = shutil.which("chromium")
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)


def big_map_folder(work):
    """1400 x 1300 cells: lidr_topography.las mapped by `sylva map` at 0.2 m, cut to 280 x 260 m."""
    from sylva import cli, mapping

    cloud = os.path.join(REAL, "lidr_topography.las")
    if not os.path.isfile(cloud):
        raise OSError("the real scan {} is missing (set SYLVA_REAL_DATA_DIR)".format(cloud))
    mapped = os.path.join(work, "topography_map")
    if cli.main(["map", cloud, "-o", mapped, "--resolution", "0.2", "--quiet"]) != 0:
        raise RuntimeError("sylva map failed on " + cloud)
    grid = mapping.load_map(os.path.join(mapped, "map.sylvamap"))
    lo = np.asarray(grid.min_corner, float)
    sub = grid.sub_map(lo + 0.05, lo + np.array([280.0, 260.0]) - 0.05)
    folder = os.path.join(work, "big")
    os.makedirs(folder, exist_ok=True)
    mapping.save_map(sub, os.path.join(folder, "map.sylvamap"))
    shutil.copy(os.path.join(mapped, "summary.json"), os.path.join(folder, "map_summary.json"))
    rng = np.random.default_rng(7)
    lo_s, hi_s = np.asarray(sub.min_corner) + np.asarray(sub.geo_origin)[:2], \
        np.asarray(sub.max_corner) + np.asarray(sub.geo_origin)[:2]
    n = int(round(0.14 * 140 * 130))
    xy = lo_s + rng.random((n, 2)) * (hi_s - lo_s)
    trees = os.path.join(folder, "trees.csv")
    with open(trees, "w") as f:
        f.write("id,x,y,dbh_m\n")
        for i, (x, y) in enumerate(xy):
            f.write("t{},{:.3f},{:.3f},{:.3f}\n".format(i + 1, x, y, rng.uniform(0.1, 0.5)))
    return folder, trees, (sub.cells_x, sub.cells_y)


def bench_map_display(work):
    folder, trees, cells = big_map_folder(work)
    server = Server(folder, "--trees", trees)
    driver = browser()
    try:
        times, stages = [], []
        for i in range(4):
            if i == 0:
                driver.get(server.url)
            else:
                driver.refresh()
            t_end = time.monotonic() + 60
            while not driver.execute_script("return document.body.dataset.ready === '1'"):
                if time.monotonic() > t_end:
                    raise TimeoutError("the page did not get ready")
                time.sleep(0.02)
            times.append(driver.execute_script("return sylvaConsole.readyAt"))
            stages.append(driver.execute_script("return sylvaConsole.timing"))
        n_trees = driver.execute_script("return Object.keys(sylvaConsole.treeMarkers).length")
    finally:
        driver.quit()
        server.close()
    return {"cells": list(cells), "trees": n_trees, "ready_ms_first_load": times[0],
            "ready_ms_reloads": times[1:], "ready_ms_reload_median": statistics.median(times[1:]),
            "stages_ms": stages,
            "target_ms": 1000,
            "note": "ms from navigation start; stages: stand and trees fetched (data_ms), trees drawn (trees_ms); "
                    "the rest is the pictures' transfer and decoding"}


class Stream:
    """An SSE client counting messages and distinct machine times while a mission runs."""

    def __init__(self, server):
        self.messages, self.states = [], []
        self.stop = False
        self.thread = threading.Thread(target=self._run, args=(server,), daemon=True)
        self.thread.start()

    def _run(self, server):
        conn = http.client.HTTPConnection(server.host, server.port, timeout=60)
        conn.request("GET", "/api/stream")
        r = conn.getresponse()
        last_t = None
        while not self.stop:
            line = r.readline()
            if not line:
                break
            if not line.startswith(b"data: "):
                continue
            now = time.monotonic()
            msg = json.loads(line[6:])
            st = (msg.get("mission") or {}).get("state") or {}
            if (msg.get("mission") or {}).get("phase") == "running":
                self.messages.append(now)
                t = st.get("machine_time_s")
                if t is not None and t != last_t:
                    self.states.append(now)
                    last_t = t
        conn.close()

    def rates(self):
        def rate(ts):
            if len(ts) < 2:
                return None
            return (len(ts) - 1) / (ts[-1] - ts[0])

        gaps = np.diff(self.states) if len(self.states) > 2 else np.array([np.nan])
        return {"messages_per_s": rate(self.messages), "distinct_states_per_s": rate(self.states),
                "longest_gap_s": float(np.nanmax(gaps)), "messages": len(self.messages)}


def per_tree(summary):
    trees = [t for t in summary["trees"] if t["machine_time_s"] > 0]
    return {"trees": [(t["id"], t["status"], round(t["compute_time_s"], 4)) for t in trees],
            "mean_compute_per_tree_s": float(np.mean([t["compute_time_s"] for t in trees])) if trees else None,
            "mission_wall_s": summary["times"]["mission_wall_time_s"],
            "machine_time_s": summary["times"]["mission_machine_time_s"]}


def wait_mission(get, timeout_s=1800):
    t_end = time.monotonic() + timeout_s
    while True:
        m = get()
        if m["phase"] in ("finished", "failed", "aborted"):
            return m
        if time.monotonic() > t_end:
            raise TimeoutError("mission did not end")
        time.sleep(1.0)


def finish(server, stream, summary_path):
    """Waits for the console's mission to end; its computing per tree and process CPU time."""
    m = wait_mission(lambda: server.json("GET", "/api/mission/state"))
    stream.stop = True
    with open(summary_path) as f:
        out = per_tree(json.load(f))
    out.update(process_cpu_s=m["result"]["process_cpu_s"], phase=m["phase"])
    return out


def bench_mission(work):
    from sylva.console import Console, Stand, build_demo_stand, default_demo_folder

    folder = default_demo_folder()
    if not os.path.isfile(os.path.join(folder, "map.sylvamap")):
        build_demo_stand(folder)
    stand = Stand(folder, progress=False)
    ids = stand.demo_selection(2)
    out = {"stand": folder, "trees": ids}
    summary_path = os.path.join(stand.folder, "console_mission", "summary.json")

    # Reference: the same mission process without the console's hook, nobody watching.
    log("mission without the console")
    console = Console(stand)
    console.set_harvest([{"id": i} for i in ids])
    console.start_mission(watch=False)
    m = wait_mission(console.mission.snapshot)
    console.close()
    with open(summary_path) as f:
        out["reference"] = per_tree(json.load(f))
    out["reference"]["phase"] = m["phase"]
    out["reference"]["process_cpu_s"] = m["result"]["process_cpu_s"]

    server = Server(folder)
    try:
        log("mission with the console and one live stream")
        server.json("PUT", "/api/harvest", {"trees": [{"id": i} for i in ids]})
        stream = Stream(server)
        server.json("POST", "/api/mission/start", {})
        out["with_console"] = finish(server, stream, summary_path)
        out["live_view"] = stream.rates()

        log("mission with 20 clients polling at 10 Hz for 60 s")
        stream = Stream(server)
        server.json("POST", "/api/mission/start", {})
        results = []
        lock = threading.Lock()

        def poll():
            conn = http.client.HTTPConnection(server.host, server.port, timeout=10)
            t_end = time.monotonic() + 60.0
            nxt = time.monotonic()
            while time.monotonic() < t_end:
                t0 = time.monotonic()
                try:
                    conn.request("GET", "/api/mission/state")
                    r = conn.getresponse()
                    r.read()
                    ok = r.status == 200
                except (OSError, http.client.HTTPException):
                    ok = False
                    conn.close()
                    conn = http.client.HTTPConnection(server.host, server.port, timeout=10)
                with lock:
                    results.append((ok, time.monotonic() - t0))
                nxt += 0.1
                time.sleep(max(0.0, nxt - time.monotonic()))
            conn.close()

        threads = [threading.Thread(target=poll) for _ in range(20)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        out["with_20_pollers"] = finish(server, stream, summary_path)
        lat = np.array([r[1] for r in results])
        out["load_20_clients"] = {"requests": len(results), "failed": sum(1 for r in results if not r[0]),
                                  "requests_per_s": len(results) / 60.0,
                                  "latency_ms_p50": float(np.percentile(lat, 50) * 1e3),
                                  "latency_ms_p95": float(np.percentile(lat, 95) * 1e3),
                                  "latency_ms_max": float(lat.max() * 1e3),
                                  "live_view_during_load": stream.rates()}
    finally:
        server.close()
    ref = out["reference"]["mean_compute_per_tree_s"]
    for k in ("with_console", "with_20_pollers"):
        v = out[k]["mean_compute_per_tree_s"]
        out[k]["change_vs_reference_percent"] = 100.0 * (v - ref) / ref if ref and v is not None else None
        c0, c1 = out["reference"]["process_cpu_s"], out[k]["process_cpu_s"]
        out[k]["process_cpu_change_percent"] = 100.0 * (c1 - c0) / c0
    return out


def main():
    work = tempfile.mkdtemp(prefix="sylva-bench-console-")
    t0 = time.monotonic()
    res = {"load_average_at_start": os.getloadavg()}
    try:
        for name, part in (("map_display", bench_map_display), ("mission", bench_mission)):
            log(name)
            try:
                res[name] = part(work)
            except Exception as exc:  # the other part's figures still count
                res[name] = {"error": "{}: {}".format(type(exc).__name__, exc)}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    res["load_average_at_end"] = os.getloadavg()
    res["bench_s"] = time.monotonic() - t0
    print(json.dumps(res, indent=1, default=str))


if __name__ == "__main__":
    main()
