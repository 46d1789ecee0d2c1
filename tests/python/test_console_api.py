"""The console's HTTP API against a real server (``sylva console`` in a subprocess) on a
small simulated stand: the stand and its pictures, the harvest list and its files, map
corrections (recomputed occupancy, saved GeoJSON, kept over a restart), planning, the
optimised order, the token off loopback, and bad input of every kind (4xx with a message,
never a 500, never a changed map), with a fuzzer of generated bad requests."""
import http.client
import json
import os
import random
import struct
import urllib.parse
import urllib.request

import pytest

pytest.importorskip("fastapi", reason="the console needs python3-fastapi (scripts/debian-packages.txt)")
pytest.importorskip("uvicorn", reason="the console needs python3-uvicorn (scripts/debian-packages.txt)")

from sylva import mapping, mission  # noqa: E402
from sylva.console.client import ConsoleClient, ConsoleError  # noqa: E402

import console_setup  # noqa: E402


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return console_setup.fresh_copy(tmp_path_factory.mktemp("api"))


@pytest.fixture(scope="module")
def server(folder):
    with console_setup.running_console(folder) as (url, proc):
        yield url, proc


@pytest.fixture
def client(server):
    return ConsoleClient(server[0])


def raw_request(url, method, path, body=None, headers=None):
    """(status, parsed body) without the client's encoding: any bytes, any headers."""
    parts = urllib.parse.urlsplit(url)
    conn = http.client.HTTPConnection(parts.hostname, parts.port, timeout=60)
    conn.request(method, path, body=body, headers=headers or {})
    r = conn.getresponse()
    data = r.read()
    conn.close()
    try:
        return r.status, json.loads(data)
    except ValueError:
        return r.status, data


def test_stand_pictures_and_trees(client, server):
    st = client.get("/api/stand")
    assert st["cells_x"] == 150 and st["cells_y"] == 150 and st["simulated"]
    assert {"elevation", "traversability", "occupancy", "high"} <= {p["name"] for p in st["pictures"]}
    listed = client.get("/api/trees")
    trees = listed["trees"]
    assert len(trees) > 20 and all(t["dbh_m"] is None or 0 < t["dbh_m"] < 1.5 for t in trees)
    # The trees build_demo_stand detected, kept for the same cloud bytes and parameters; a
    # plausible detection has no warning.
    assert listed["from_cache"] and listed["warnings"] == [] and st["trees_warnings"] == []
    for name in ("elevation", "occupancy", "high"):
        status, png = raw_request(server[0], "GET", "/api/layers/{}.png".format(name))
        assert status == 200 and png[:8] == b"\x89PNG\r\n\x1a\n"
        w, h = struct.unpack(">II", png[16:24])
        assert (w, h) == (st["cells_x"], st["cells_y"])
    # The page and Debian's Leaflet are served locally.
    status, page = raw_request(server[0], "GET", "/")
    assert status == 200 and b"/leaflet/leaflet.js" in page
    status, js = raw_request(server[0], "GET", "/leaflet/leaflet.js")
    assert status == 200 and b"Leaflet" in js[:2000]
    spec = client.get("/api/openapi.json")
    assert "/api/corrections" in spec["paths"] and "/api/mission/command" in spec["paths"]


def test_harvest_list_order_remove_and_files(client, folder):
    trees = client.get("/api/trees")["trees"]
    ids = [t["id"] for t in trees[:4]]
    for i in ids[:3]:
        client.post("/api/harvest/add", {"id": i})
    assert [t["id"] for t in client.get("/api/state")["harvest"]] == ids[:3]
    with pytest.raises(ConsoleError) as e:
        client.post("/api/harvest/add", {"id": ids[0]})
    assert e.value.status == 400 and "already" in e.value.message
    h = client.get("/api/state")["harvest"]
    client.put("/api/harvest", {"trees": [h[2], h[0], h[1]]})
    assert [t["id"] for t in client.get("/api/state")["harvest"]] == [ids[2], ids[0], ids[1]]
    client.delete("/api/harvest/" + ids[0])
    assert [t["id"] for t in client.get("/api/state")["harvest"]] == [ids[2], ids[1]]
    # Export as the CLI reads it (sylva.mission.load_tree_list), then import it back.
    for fmt in ("csv", "geojson"):
        text = client.request("GET", "/api/harvest/export?format=" + fmt)[1]
        text = text if isinstance(text, str) else json.dumps(text)  # the client parses GeoJSON
        path = os.path.join(folder, "exported." + fmt)
        with open(path, "w") as f:
            f.write(text)
        read = mission.load_tree_list(path)
        assert [t.id for t in read] == [ids[2], ids[1]]
        by_id = {t["id"]: t for t in trees}
        assert abs(read[0].position_m[0] - by_id[ids[2]]["x"]) < 1e-6
        client.put("/api/harvest", {"trees": []})
        client.request("POST", "/api/harvest/import?format=" + fmt, text.encode(), raw=True)
        assert [t["id"] for t in client.get("/api/state")["harvest"]] == [ids[2], ids[1]]
    saved = client.post("/api/harvest/save?path=harvest.geojson")["file"]
    assert os.path.dirname(saved) == os.path.realpath(folder)
    client.put("/api/harvest", {"trees": []})
    client.post("/api/harvest/load?path=harvest.geojson")
    assert [t["id"] for t in client.get("/api/state")["harvest"]] == [ids[2], ids[1]]
    # A snag in the list stays one through the file (its class column), as the selection reads it.
    h = client.get("/api/state")["harvest"]
    client.put("/api/harvest", {"trees": [dict(h[0], snag=True), h[1]]})
    text = client.request("GET", "/api/harvest/export?format=csv")[1]
    assert text.splitlines()[0].endswith(",class") and text.splitlines()[1].endswith(",snag")
    client.request("POST", "/api/harvest/import?format=csv", text.encode(), raw=True)
    assert [t["snag"] for t in client.get("/api/state")["harvest"]] == [True, False]
    with pytest.raises(ConsoleError) as e:
        client.put("/api/harvest", {"trees": [dict(h[0], snag="yes")]})
    assert e.value.status == 422 and "snag" in e.value.message


def test_plan_and_optimise(client, folder):
    import time

    targets = console_setup.mission_tree_ids(folder, 2)  # trees the demo's selection finds reachable
    trees = client.get("/api/trees")["trees"]
    other = [t["id"] for t in trees if t["id"] not in targets and t["dbh_m"]][0]
    client.put("/api/harvest", {"trees": [{"id": targets[1]}, {"id": other}, {"id": targets[0]}]})
    client.post("/api/plan")
    t_end = time.monotonic() + 120
    while client.get("/api/state")["planning"]["status"] == "running":
        assert time.monotonic() < t_end, "planning did not finish"
        time.sleep(0.5)
    p = client.get("/api/state")["planning"]
    assert p["status"] == "done" and [r["tree_id"] for r in p["results"]] == [targets[1], other, targets[0]]
    by_id = {r["tree_id"]: r for r in p["results"]}
    for tid in targets:
        r = by_id[tid]
        assert r["status"] == "success", r
        assert len(r["path"]) > 1 and len(r["approach_pose"]) == 3 and r["approach_poses"]["feasible"] > 0
        assert r["trunks_checked"] > 0  # the mission's grab check against the stem layer's trunks
    r = by_id[other]
    a = r["approach_poses"]
    assert a["candidates"] > 0
    if r["status"] == "no_approach_pose":  # why not: every candidate removed, and by what
        assert a["feasible"] == 0 and a["removed_unreachable"] + a["removed_in_collision"] + \
            a["removed_by_grab_check"] + a["removed_by_swing_check"] + a["removed_by_heuristics"] == a["candidates"]
    # The second leg starts where the first ended.
    assert by_id[other]["start"] == pytest.approx(by_id[targets[1]]["approach_pose"]) or \
        by_id[targets[1]]["status"] != "success"
    o = client.post("/api/harvest/optimise")
    assert sorted(o["order"] + [s["id"] for s in o["skipped"]]) == sorted([targets[1], other, targets[0]])
    assert set(targets) <= set(o["order"])
    assert o["operator_length_m"] > 0 and o["saved_m"] >= -1e-6 and o["saved_percent"] >= -1e-6
    assert o["saved_m"] == pytest.approx(o["operator_length_m"] - o["optimised_length_m"])
    assert [t["id"] for t in client.get("/api/state")["harvest"]][:len(o["order"])] == o["order"]


def test_corrections_recompute_save_and_survive_restart(folder):
    centre, obstacles = console_setup.obstacle_square(folder)
    with console_setup.running_console(folder) as (url, _):
        c = ConsoleClient(url)
        before = c.get("/api/cell?x={}&y={}".format(*centre))
        r = c.post("/api/corrections", {"polygon": console_setup.square(centre, 0.8), "mode": "traversable", "note": "understory"})
        assert r["occupancy"]["obstacle"] < r["occupancy_before"]["obstacle"]
        assert r["occupancy_before"]["obstacle"] - r["occupancy"]["obstacle"] >= obstacles // 2
        after = c.get("/api/cell?x={}&y={}".format(*centre))["layers"]
        assert after["traversability"] == 1.0 and after["occupancy"] == 0.0
        del before
        path = os.path.join(folder, "corrections.geojson")
        saved = mapping.MapCorrections.load(path)  # the file `sylva map --corrections` reads
        assert len(saved) == 1 and saved.corrections[0].mode_name == "traversable"
        served = c.request("GET", "/api/corrections.geojson")[1]
        assert served["features"][0]["properties"]["mode"] == "traversable"  # the client parses GeoJSON
    with console_setup.running_console(folder) as (url, _):
        c = ConsoleClient(url)
        assert len(c.get("/api/state")["corrections"]) == 1
        assert c.get("/api/cell?x={}&y={}".format(*centre))["layers"]["occupancy"] == 0.0
        c.delete("/api/corrections/0")
        assert c.get("/api/cell?x={}&y={}".format(*centre))["layers"]["occupancy"] == 1.0 or \
            c.get("/api/cell?x={}&y={}".format(*centre))["layers"]["traversability"] < 1.0
        assert len(mapping.MapCorrections.load(os.path.join(folder, "corrections.geojson"))) == 0


def _map_fingerprint(url, folder):
    c = ConsoleClient(url)
    s = c.get("/api/state")
    path = os.path.join(folder, "corrections.geojson")
    text = open(path).read() if os.path.exists(path) else None
    return json.dumps([s["corrections"], s["occupancy"], s["harvest"]], sort_keys=True), text


BAD_REQUESTS = [
    # (method, path, body, headers, expected status)
    ("POST", "/api/corrections", b'{"polygon": [[1, 2], [NaN, 3], [4, 5]], "mode": "traversable"}', None, 422),
    ("POST", "/api/corrections", b'{"polygon": [[1, 2], [Infinity, 3], [4, 5]], "mode": "traversable"}', None, 422),
    ("POST", "/api/corrections", b'{"polygon": [[1, 2], [2, 3]], "mode": "traversable"}', None, 422),
    ("POST", "/api/corrections", b'{"polygon": [[1, 1], [2, 2], [3, 3]], "mode": "traversable"}', None, 400),
    ("POST", "/api/corrections", b'{"polygon": [[500, 500], [501, 500], [501, 501]], "mode": "traversable"}', None,
     400),
    ("POST", "/api/corrections", b'{"polygon": [[1, 1], [5, 1], [5, 5]], "mode": "flying"}', None, 422),
    ("POST", "/api/corrections", b'{"polygon": "square", "mode": "traversable"}', None, 422),
    ("POST", "/api/corrections", json.dumps({"polygon": [[float(i % 7), float(i % 5)] for i in range(20001)],
                                             "mode": "traversable"}).encode(), None, 422),
    # A billion vertices announced: refused before a byte of it is read.
    ("POST", "/api/corrections", b'{"polygon": [', {"Content-Length": str(16 * 10 ** 9)}, 413),
    ("POST", "/api/corrections", b'{"polygon": [[1,', None, 422),
    ("POST", "/api/corrections", b'', None, 422),
    ("POST", "/api/corrections", b'[' * 100000, None, 400),  # deeper than the JSON parser recurses
    ("POST", "/api/corrections", b'\xff\xfe\x00garbage', None, 422),
    ("PUT", "/api/harvest", b'{"trees": [{"id": "x", "x": 1e6, "y": 3}]}', None, 400),
    ("PUT", "/api/harvest", b'{"trees": [{"id": "x", "x": -3, "y": 3}]}', None, 400),
    ("PUT", "/api/harvest", b'{"trees": [{"id": "nope"}]}', None, 400),
    ("PUT", "/api/harvest", b'{"trees": [{"id": "a", "x": 5, "y": 5}, {"id": "a", "x": 6, "y": 6}]}', None, 400),
    ("PUT", "/api/harvest", b'{"trees": [{"id": "a", "x": 5, "y": 5, "dbh_m": -1}]}', None, 400),
    ("PUT", "/api/harvest", json.dumps({"trees": [{"id": "t%d" % i, "x": 5.0, "y": 5.0} for i in range(100000)]})
     .encode(), None, 413),
    ("PUT", "/api/harvest", json.dumps({"trees": [{"id": "t%d" % i, "x": 5.0, "y": 5.0} for i in range(1001)]})
     .encode(), None, 422),
    ("PUT", "/api/harvest", b'[]', None, 422),
    ("POST", "/api/harvest/add", b'{"id": 12}', None, 400),
    ("POST", "/api/harvest/load?path=../../../etc/passwd.csv", b'', None, 400),
    ("POST", "/api/harvest/load?path=/etc/hosts.csv", b'', None, 400),
    ("POST", "/api/harvest/save?path=../escaped.csv", b'', None, 400),
    ("POST", "/api/harvest/save?path=map.sylvamap", b'', None, 400),
    ("POST", "/api/harvest/import?format=csv", b'x,y\n1,nan\n', None, 400),
    ("POST", "/api/harvest/import?format=csv", b'no,header\n', None, 400),
    ("POST", "/api/harvest/import?format=geojson", b'{"type": "FeatureCollection", "features": [', None, 400),
    ("POST", "/api/harvest/import?format=geojson",
     b'{"type":"FeatureCollection","features":[{"type":"Feature","geometry":{"type":"Point","coordinates":[9e9,1]},'
     b'"properties":{"id":"far"}}]}', None, 400),
    ("POST", "/api/harvest/import?format=shp", b'x,y\n1,1\n', None, 422),
    ("GET", "/api/cell?x=nan&y=3", None, None, 400),
    ("GET", "/api/cell?x=1e9&y=3", None, None, 400),
    ("GET", "/api/cell?x=abc&y=3", None, None, 422),
    ("GET", "/api/layers/..%2F..%2Fetc%2Fpasswd.png", None, None, 404),
    ("GET", "/api/layers/nosuch.png", None, None, 400),
    ("GET", "/leaflet/../../../etc/passwd", None, None, 404),
    ("GET", "/leaflet/%2e%2e/%2e%2e/etc/passwd", None, None, 404),
    ("PUT", "/api/start", b'{"x": NaN, "y": 1}', None, 422),
    ("PUT", "/api/start", b'{"x": 1000, "y": 1}', None, 400),
    ("POST", "/api/mission/command", b'{"command": "stop"}', None, 400),
    ("POST", "/api/mission/command", b'{"command": "explode"}', None, 422),
    ("POST", "/api/mission/start", b'{"trees": ["not-listed"]}', None, 400),
    ("POST", "/api/mission/start", b'{"planning_time_s": 1e9}', None, 400),
    ("DELETE", "/api/corrections/99", None, None, 404),
    ("DELETE", "/api/corrections/-1", None, None, 404),
    ("GET", "/api/no/such/endpoint", None, None, 404),
]


def test_bad_input_gets_4xx_and_leaves_the_map(server, folder):
    url = server[0]
    before = _map_fingerprint(url, folder)
    for method, path, body, headers, expected in BAD_REQUESTS:
        h = {"Content-Type": "application/json"}
        h.update(headers or {})
        status, data = raw_request(url, method, path, body, h)
        assert status == expected, (method, path, (body or b"")[:80], status, data)
        if isinstance(data, dict):
            assert data.get("error"), (path, data)
    assert _map_fingerprint(url, folder) == before
    assert console_setup.alive(url)


def _fuzz_bodies(rng):
    atoms = [None, True, 0, -1, 1e308, -1e308, 1.5, "", "x" * 5000, "\u00e9\u0000", [], {}, [[]], "NaN"]

    def value(depth=0):
        r = rng.random()
        if depth > 3 or r < 0.4:
            return rng.choice(atoms)
        if r < 0.7:
            return [value(depth + 1) for _ in range(rng.randint(0, 5))]
        return {rng.choice(["polygon", "mode", "trees", "id", "x", "y", "note", "command", "dbh_m", "yaw_rad"]):
                value(depth + 1) for _ in range(rng.randint(0, 4))}

    while True:
        kind = rng.random()
        if kind < 0.15:  # truncated or broken JSON
            text = json.dumps(value())
            yield text[:rng.randint(0, max(0, len(text) - 1))].encode() + rng.choice([b"", b"}", b"]]", b"\xff"])
        elif kind < 0.3:
            yield bytes(rng.randint(0, 255) for _ in range(rng.randint(1, 200)))
        else:
            v = value()
            if isinstance(v, dict):  # never a valid request by chance: each of these fields is wrong
                v.update(mode="not-a-mode", trees="not-a-list", x="not-a-number", id="no-such-tree",
                         command="not-a-command")
            yield json.dumps(v, allow_nan=True).replace("\"NaN\"", "NaN").encode()


FUZZ_TARGETS = [("POST", "/api/corrections"), ("PUT", "/api/harvest"), ("POST", "/api/harvest/add"),
                ("PUT", "/api/start"), ("POST", "/api/mission/command"),
                ("POST", "/api/harvest/import?format=csv"), ("POST", "/api/harvest/import?format=geojson"),
                ("DELETE", "/api/corrections/{}"), ("DELETE", "/api/harvest/{}"), ("GET", "/api/cell?x={}&y={}"),
                ("POST", "/api/harvest/load?path={}"), ("GET", "/api/layers/{}.png")]


def test_fuzz_generated_bad_requests(server, folder):
    url = server[0]
    rng = random.Random(17)
    bodies = _fuzz_bodies(rng)
    junk = ["..", "../x", "%00", "-1", "1e400", "nan", "\u2603", "a" * 300, "", "%2e%2e%2f", "99999999999999999999"]
    before = _map_fingerprint(url, folder)
    codes = {}
    for i in range(300):
        method, path = rng.choice(FUZZ_TARGETS)
        path = path.format(*[urllib.parse.quote(rng.choice(junk), safe="") for _ in range(path.count("{}"))])
        body = next(bodies) if method in ("POST", "PUT") else None
        ctype = rng.choice(["application/json", "text/plain", "application/x-www-form-urlencoded", ""])
        status, data = raw_request(url, method, path, body, {"Content-Type": ctype} if ctype else {})
        codes[status] = codes.get(status, 0) + 1
        assert 400 <= status < 500 or (status == 200 and method == "GET"), \
            (method, path, (body or b"")[:120], status, data)
    assert _map_fingerprint(url, folder) == before
    assert console_setup.alive(url)
    assert sum(v for k, v in codes.items() if 400 <= k < 500) >= 250


def test_token_required_off_loopback(folder):
    with console_setup.running_console(folder, "--host", "0.0.0.0", "--token", "s3cret-token") as (url, _):
        assert "token=s3cret-token" in url
        base = url.split("?")[0].rstrip("/")
        for path in ("/", "/api/stand", "/api/state", "/api/stream", "/leaflet/leaflet.js", "/api/layers/elevation.png",
                     "/api/openapi.json"):
            status, data = raw_request(base, "GET", path)
            assert status == 401, (path, status)
            assert "token" in data["error"]
        status, _ = raw_request(base, "POST", "/api/corrections", b'{"polygon": [[1,1],[5,1],[5,5]], "mode": "unknown"}',
                                {"Content-Type": "application/json"})
        assert status == 401
        assert raw_request(base, "GET", "/api/stand", headers={"Authorization": "Bearer wrong"})[0] == 401
        assert raw_request(base, "GET", "/api/stand?token=wrong")[0] == 401
        assert raw_request(base, "GET", "/api/stand", headers={"Authorization": "Bearer s3cret-token"})[0] == 200
        # The page URL with the token sets the cookie the page's later requests carry.
        parts = urllib.parse.urlsplit(url)
        conn = http.client.HTTPConnection(parts.hostname, parts.port, timeout=30)
        conn.request("GET", "/?" + parts.query)
        r = conn.getresponse()
        r.read()
        cookie = r.getheader("Set-Cookie").split(";")[0]
        assert r.status == 200 and cookie.startswith("sylva_console_token=")
        assert raw_request(base, "GET", "/api/state", headers={"Cookie": cookie})[0] == 200
        # The live stream with the token answers with events.
        conn = http.client.HTTPConnection(parts.hostname, parts.port, timeout=30)
        conn.request("GET", "/api/stream?token=s3cret-token")
        r = conn.getresponse()
        assert r.status == 200 and r.getheader("Content-Type").startswith("text/event-stream")
        assert r.readline().startswith(b"data: ")
        conn.close()
        assert ConsoleClient(url).get("/api/stand")["cells_x"] == 150


def test_loopback_refuses_other_host_names(server):
    status, data = raw_request(server[0], "GET", "/api/stand", headers={"Host": "evil.example:8080"})
    assert status == 421 and "Host" in data["error"]


REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")


def test_real_scan_mapped_detected_and_corrected(tmp_path):
    """A real terrestrial scan (data sylva did not make): `sylva console --cloud` maps it with
    the map verb, detects its stems, serves the pictures, takes a correction; no mission (no
    simulated world), and it says why."""
    cloud = os.path.join(REAL, "treels_pine_plot.las")
    if not os.path.isfile(cloud):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    folder = str(tmp_path / "pine")
    with console_setup.running_console(folder, "--cloud", cloud, timeout_s=300) as (url, _):
        c = ConsoleClient(url)
        st = c.get("/api/stand")
        assert not st["mission_available"] and "world.yaml" in st["mission_unavailable_reason"]
        assert st["cells_x"] * st["cells_y"] > 1000 and {"elevation", "occupancy"} <= {p["name"] for p in st["pictures"]}
        trees = c.get("/api/trees")["trees"]
        # 16 stems labelled by hand (reference/treels_pine_plot_stems.csv), some doubtful.
        assert 8 <= len(trees) <= 30, len(trees)
        # They are `sylva detect`'s trees (one detection, its parameters chosen from the cloud's
        # profile), in the map frame.
        from sylva.cli import main

        listed_csv = str(tmp_path / "detected.csv")
        assert main(["detect", cloud, "-o", listed_csv]) == 0
        gx, gy = st["geo_origin"][:2]
        assert sorted((round(t["x"], 3), round(t["y"], 3), t["snag"]) for t in trees) == sorted(
            (round(t.position_m[0] - gx, 3), round(t.position_m[1] - gy, 3), t.snag)
            for t in mission.load_tree_list(listed_csv))
        lo, hi = st["min_corner"], st["max_corner"]
        assert all(lo[0] - 1 <= t["x"] <= hi[0] + 1 and lo[1] - 1 <= t["y"] <= hi[1] + 1 for t in trees)
        centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2]
        r = c.post("/api/corrections", {"polygon": console_setup.square(centre, 1.0), "mode": "not_traversable"})
        assert r["occupancy"]["obstacle"] >= r["occupancy_before"]["obstacle"]
        assert c.get("/api/cell?x={}&y={}".format(*centre))["layers"]["occupancy"] == 1.0
        c.put("/api/harvest", {"trees": [{"id": trees[0]["id"]}]})
        with pytest.raises(ConsoleError) as e:
            c.post("/api/mission/start", {})
        assert e.value.status == 400 and "world.yaml" in e.value.message
        assert os.path.isfile(os.path.join(folder, "corrections.geojson"))
