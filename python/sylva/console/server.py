"""The console's HTTP server (FastAPI on uvicorn, Debian's python3-fastapi and python3-uvicorn):
the page, Leaflet from Debian's libjs-leaflet, the JSON API the page uses (and nothing else
does), its OpenAPI description at /api/openapi.json, and the live state as server-sent events.

Security: on a loopback address the console answers anyone on this computer; on any other
address every request (page, files, API, live stream) needs the token, as
``Authorization: Bearer TOKEN``, the ``token`` query parameter (the URL printed at start) or
the cookie the page gets with it; without it: 401. Requests whose Host header names another
server are refused (DNS rebinding), and bodies are limited in size before they are read.
"""
import asyncio
import hmac
import ipaddress
import json
import math
import os
import secrets
import urllib.parse
from typing import Optional

import numpy as np

from .service import MAX_HARVEST_TREES, MAX_ID_LENGTH, MAX_NOTE_LENGTH, MAX_POLYGON_VERTICES, Busy

STATIC_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "static")
#: Debian's libjs-leaflet installs Leaflet here.
LEAFLET_DIRS = ("/usr/share/javascript/leaflet",)
#: Largest request body read (a harvest list of MAX_HARVEST_TREES trees, a polygon of
#: MAX_POLYGON_VERTICES vertices or a tree-list file fit well below it).
MAX_BODY_BYTES = 2 * 1024 * 1024
#: Live stream: how often each client is sent the latest state (s), and a keep-alive when
#: nothing changed.
STREAM_PERIOD_S = 0.05
STREAM_KEEPALIVE_S = 2.0
TOKEN_COOKIE = "sylva_console_token"


def leaflet_dir():
    """Folder of Debian's Leaflet, or None."""
    for d in LEAFLET_DIRS:
        if os.path.isfile(os.path.join(d, "leaflet.js")):
            return d
    return None


LEAFLET_MISSING = ("Leaflet is not installed: the console's page uses Debian's libjs-leaflet "
                   "(apt-get install libjs-leaflet; it installs /usr/share/javascript/leaflet/leaflet.js)")


def clean(o):
    """JSON-safe copy: NaN and infinities become null, numpy values Python ones."""
    if isinstance(o, dict):
        return {str(k): clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return clean(o.tolist())
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def is_loopback(host):
    """Whether `host` (the address the server listens on: a name or an IPv4 / IPv6 address
    string) is this computer only: "localhost", "" or a loopback address (127.0.0.0/8, ::1).
    Any other name counts as not loopback, so the token is required there."""
    if host in ("localhost", ""):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Guard:
    """ASGI middleware in front of everything: Host check, token, body size limit; and no
    error escapes as a bare 500 without a JSON message."""

    def __init__(self, app, token, allowed_hosts):
        self.app = app
        self.token = token
        self.allowed_hosts = allowed_hosts

    async def _reply(self, send, status, message, headers=()):
        body = json.dumps({"error": message}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
                    + list(headers)})
        await send({"type": "http.response.body", "body": body})

    def _token_ok(self, scope):
        if self.token is None:
            return True, False
        headers = dict(scope.get("headers") or [])
        auth = headers.get(b"authorization", b"").decode("latin-1")
        if auth.startswith("Bearer ") and hmac.compare_digest(auth[7:].strip(), self.token):
            return True, False
        query = urllib.parse.parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if any(hmac.compare_digest(q, self.token) for q in query.get("token", [])):
            return True, True
        cookie = headers.get(b"cookie", b"").decode("latin-1")
        for part in cookie.split(";"):
            k, _, v = part.strip().partition("=")
            if k == TOKEN_COOKIE and hmac.compare_digest(v, self.token):
                return True, False
        return False, False

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        host = headers.get(b"host", b"").decode("latin-1")
        hostname = host[1:host.find("]")] if host.startswith("[") else host.rsplit(":", 1)[0]
        if self.allowed_hosts is not None and hostname not in self.allowed_hosts:
            return await self._reply(send, 421, "requests must name this server (Host {!r} is not one of {})".format(
                host, ", ".join(sorted(self.allowed_hosts))))
        ok, from_query = self._token_ok(scope)
        if not ok:
            return await self._reply(send, 401, "this console needs its token: the URL printed at start "
                                                "(?token=...) or the header 'Authorization: Bearer TOKEN'",
                                     [(b"www-authenticate", b"Bearer")])
        length = headers.get(b"content-length")
        if length is not None:
            try:
                n = int(length)
            except ValueError:
                return await self._reply(send, 400, "Content-Length is not a number")
            if n > MAX_BODY_BYTES:
                return await self._reply(send, 413, "request body of {} bytes: at most {} are read".format(
                    n, MAX_BODY_BYTES))
        received = [0]
        too_large = [False]

        async def limited_receive():
            msg = await receive()
            if msg["type"] == "http.request":
                received[0] += len(msg.get("body", b""))
                if received[0] > MAX_BODY_BYTES:
                    too_large[0] = True
                    raise _BodyTooLarge()
            return msg

        started = [False]

        async def tracking_send(msg):
            if msg["type"] == "http.response.start":
                started[0] = True
                if from_query:  # the page's later requests (scripts, pictures, stream) carry the cookie
                    cookie = "{}={}; Path=/; HttpOnly; SameSite=Strict".format(TOKEN_COOKIE, self.token)
                    msg = dict(msg, headers=list(msg.get("headers", [])) + [(b"set-cookie", cookie.encode())])
            await send(msg)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _BodyTooLarge:
            if not started[0]:
                await self._reply(send, 413, "request body larger than {} bytes".format(MAX_BODY_BYTES))


class _BodyTooLarge(Exception):
    pass


def create_app(console, token=None, allowed_hosts=None, stopping=None):
    """The FastAPI application of a Console. `token`: required on every request when set;
    `stopping()` true ends the live streams (the server shuts down)."""
    from fastapi import Body, FastAPI, HTTPException, Query, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import FileResponse, JSONResponse, Response, StreamingResponse
    from pydantic import BaseModel, Field, StrictBool, confloat, conlist, constr
    from starlette.exceptions import HTTPException as StarletteHTTPException

    Finite = confloat(allow_inf_nan=False)
    Id = constr(min_length=1, max_length=MAX_ID_LENGTH)
    Mode = constr(regex="^(traversable|not_traversable|unknown)$")
    Localization = constr(regex="^(scans|machine)$")
    Command = constr(regex="^(stop|resume|abort)$")
    MachineName = constr(regex="^(sim|can)$")
    Note = constr(max_length=MAX_NOTE_LENGTH)

    class TreeIn(BaseModel):
        id: Optional[Id] = None
        x: Optional[Finite] = None
        y: Optional[Finite] = None
        dbh_m: Optional[Finite] = None
        snag: Optional[StrictBool] = None  # a snag (dead stem broken off, no crown): the file's class

    class HarvestIn(BaseModel):
        trees: conlist(TreeIn, max_items=MAX_HARVEST_TREES)

    class AddTreeIn(BaseModel):
        id: Id

    class CorrectionIn(BaseModel):
        polygon: conlist(conlist(Finite, min_items=2, max_items=2), min_items=3, max_items=MAX_POLYGON_VERTICES) = \
            Field(..., description="vertices [x, y] in map coordinates (m)")
        mode: Mode
        note: Note = ""

    class StartPoseIn(BaseModel):
        x: Finite
        y: Finite
        yaw_rad: Finite = 0.0

    class MissionIn(BaseModel):
        trees: Optional[conlist(Id, max_items=MAX_HARVEST_TREES)] = Field(
            None, description="ids of harvest-list trees to visit (default: the whole list)")
        planning_time_s: Optional[Finite] = None
        localization: Optional[Localization] = None
        machine: Optional[MachineName] = Field(None, description="sim, or can: the simulated machine behind the HEAP "
                                                                 "CAN bus (default: the console's --machine)")

    class CommandIn(BaseModel):
        command: Command

    app = FastAPI(title="sylva console", version="1", openapi_url="/api/openapi.json", docs_url=None,
                  redoc_url=None,
                  description="The operator's console of sylva: the JSON API its page uses. Coordinates are "
                              "map metres (x east, y north); tree-list files are in source coordinates.")

    def ok(data, status=200):
        return JSONResponse(clean(data), status_code=status)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request, exc):
        msgs = []
        for e in exc.errors()[:5]:
            loc = ".".join(str(p) for p in e.get("loc", ()) if p != "body")
            msgs.append("{}: {}".format(loc or "body", e.get("msg")))
        return JSONResponse({"error": "invalid request: " + "; ".join(msgs)}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request, exc):
        return JSONResponse({"error": str(exc.detail)}, status_code=exc.status_code)

    @app.exception_handler(ValueError)
    async def _bad(request, exc):
        return JSONResponse({"error": str(exc)}, status_code=400)

    @app.exception_handler(KeyError)
    async def _missing(request, exc):
        return JSONResponse({"error": str(exc.args[0]) if exc.args else "not found"}, status_code=404)

    @app.exception_handler(Busy)
    async def _busy(request, exc):
        return JSONResponse({"error": str(exc)}, status_code=409)

    @app.exception_handler(OSError)
    async def _os(request, exc):
        return JSONResponse({"error": str(exc)}, status_code=400)

    # ---- page and files ---------------------------------------------------------------

    @app.get("/", include_in_schema=False)
    def page():
        return FileResponse(os.path.join(STATIC_DIR, "index.html"), headers={"Cache-Control": "no-cache"})

    @app.get("/static/{name}", include_in_schema=False)
    def static(name: str):
        if name not in ("console.js", "console.css"):
            raise HTTPException(404, "no such file")
        return FileResponse(os.path.join(STATIC_DIR, name), headers={"Cache-Control": "no-cache"})

    @app.get("/leaflet/{path:path}", include_in_schema=False)
    def leaflet(path: str):
        d = leaflet_dir()
        if d is None:
            return JSONResponse({"error": LEAFLET_MISSING}, status_code=404)
        root = os.path.realpath(d)
        full = os.path.realpath(os.path.join(root, path))
        if not full.startswith(root + os.sep) or not os.path.isfile(full):
            raise HTTPException(404, "no such Leaflet file")
        return FileResponse(full)

    # ---- API ----------------------------------------------------------------------------

    @app.get("/api/stand", summary="The stand: map extent, pictures, start pose, machine footprint, limits")
    def stand():
        return ok(console.info())

    @app.get("/api/trees", summary="Detected trees (map coordinates): id, x, y, dbh_m, score; the detection's "
                                    "warnings")
    def trees():
        return ok({"trees": console.stand.trees, "source": console.stand.trees_source,
                   "warnings": console.stand.trees_warnings, "from_cache": console.stand.trees_from_cache})

    @app.get("/api/layers/{name}.png", summary="Picture of a map layer (PNG, one pixel per cell, north up)",
             response_class=Response)
    def layer(name: str):
        return Response(console.picture(name), media_type="image/png", headers={"Cache-Control": "no-cache"})

    @app.get("/api/cell", summary="Layer values of the map cell at (x, y)")
    def cell(x: float = Query(...), y: float = Query(...)):
        return ok(console.cell(x, y))

    @app.get("/api/state", summary="The console's whole state: harvest list, planning, corrections, mission")
    def state():
        s = console.state()
        s["mission"] = console.mission.snapshot()
        return ok(s)

    @app.put("/api/harvest", summary="Replace the harvest list (operator's order)")
    def put_harvest(body: HarvestIn):
        return ok({"harvest": console.set_harvest([t.dict(exclude_none=True) for t in body.trees])})

    @app.post("/api/harvest/add", summary="Append a detected tree to the harvest list (a click on the map)")
    def add_tree(body: AddTreeIn):
        return ok({"harvest": console.add_tree(body.id)})

    @app.delete("/api/harvest/{tree_id}", summary="Remove a tree from the harvest list")
    def remove_tree(tree_id: str):
        return ok({"harvest": console.remove_tree(tree_id)})

    @app.post("/api/harvest/optimise", summary="The MissionPlanner's order; the path saved in m and %")
    def optimise():
        return ok(console.optimise_order())

    @app.get("/api/harvest/export", summary="The harvest list as CSV or GeoJSON (as the CLI reads it)")
    def export(format: str = Query("csv", regex="^(csv|geojson)$")):
        text = console.export_harvest(format)
        media = "text/csv" if format == "csv" else "application/geo+json"
        return Response(text, media_type=media,
                        headers={"Content-Disposition": 'attachment; filename="harvest.{}"'.format(format)})

    @app.post("/api/harvest/save", summary="Write the harvest list to a tree-list file in the map folder")
    def save_harvest(path: str = Query(..., description="file name in the map folder (.csv, .geojson)")):
        return ok({"file": console.export_harvest_file(path)})

    @app.post("/api/harvest/load", summary="Replace the harvest list by a tree-list file of the map folder")
    def load_harvest(path: str = Query(..., description="file name in the map folder (.csv, .geojson)")):
        return ok({"harvest": console.import_harvest_file(path)})

    @app.post("/api/harvest/import", summary="Replace the harvest list by a CSV or GeoJSON tree list (the body)")
    async def import_(request: Request, format: str = Query(..., regex="^(csv|geojson)$")):
        raw = await request.body()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ValueError("the tree list is not UTF-8 text")
        return ok({"harvest": await asyncio.get_running_loop().run_in_executor(
            None, console.import_harvest, text, format)})

    @app.post("/api/corrections", summary="Add a map correction; occupancy is recomputed and saved at once")
    def add_correction(body: CorrectionIn):
        return ok(console.add_correction(body.polygon, body.mode, body.note))

    @app.delete("/api/corrections/{index}", summary="Remove a map correction")
    def remove_correction(index: int):
        return ok(console.remove_correction(index))

    @app.get("/api/corrections.geojson", summary="The corrections file as saved next to the map")
    def corrections_file():
        return Response(console.stand.corrections.to_geojson(), media_type="application/geo+json")

    @app.put("/api/start", summary="Set the start pose of planning (map coordinates)")
    def set_start(body: StartPoseIn):
        return ok({"start_pose": console.set_start(body.x, body.y, body.yaw_rad)})

    @app.post("/api/plan", summary="Plan every tree of the harvest list (background; results in /api/state)")
    def plan():
        return ok(console.plan())

    @app.post("/api/mission/start", summary="Start the mission on the harvest list in its own process")
    def mission_start(body: MissionIn = Body(MissionIn())):
        return ok(console.start_mission(body.trees, body.planning_time_s, body.localization, body.machine))

    @app.post("/api/mission/command", summary="Operator command: stop (safe stop), resume, abort")
    def mission_command(body: CommandIn):
        return ok({"phase": console.mission_command(body.command)})

    @app.get("/api/mission", summary="The mission's live state and its whole history (events, path, plans, log)")
    def mission():
        return ok(console.mission.snapshot())

    live_cache = {"key": None, "body": b""}

    @app.get("/api/mission/state", summary="The mission's live state without the history (for polling)")
    async def mission_state():
        # Encoded once per change and answered in the event loop: many clients polling fast
        # cost the computer (and so the mission beside the server) as little as possible.
        m = console.mission
        key = (m.run_id, m.version)
        if live_cache["key"] != key:
            live_cache["body"] = json.dumps(clean(m.live())).encode()
            live_cache["key"] = key
        return Response(live_cache["body"], media_type="application/json")

    @app.get("/api/stream", summary="Server-sent events: the console's state whenever it changes",
             response_class=StreamingResponse)
    async def stream(request: Request):
        async def events():
            seen_console, seen_mission, since, run = -1, -1, None, None
            last = 0.0
            loop = asyncio.get_running_loop()
            while True:
                if await request.is_disconnected() or (stopping is not None and stopping()):
                    return
                now = loop.time()
                m = console.mission
                changed = console.version != seen_console or m.version != seen_mission
                if changed or now - last > STREAM_KEEPALIVE_S:
                    msg = {}
                    if console.version != seen_console or since is None:
                        seen_console = console.version
                        msg["console"] = console.state()
                    if m.run_id != run:
                        since, run = None, m.run_id
                    seen_mission = m.version
                    snap = m.snapshot(since)
                    since = snap["counts"]
                    msg["mission"] = snap
                    last = now
                    yield "data: " + json.dumps(clean(msg)) + "\n\n"
                await asyncio.sleep(STREAM_PERIOD_S)

        return StreamingResponse(events(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    @app.api_route("/api/{rest:path}", methods=["GET", "POST", "PUT", "DELETE", "PATCH"], include_in_schema=False)
    def unknown(rest: str):
        return JSONResponse({"error": "no API endpoint /api/{}".format(rest)}, status_code=404)

    return Guard(app, token, allowed_hosts), app


def serve(console, host="127.0.0.1", port=8080, token=None, on_ready=None):
    """Runs the console's server until interrupted. Off loopback a token is required (a new
    one is made when none is given). `on_ready(url)` is called once it listens."""
    import uvicorn

    if not is_loopback(host) and not token:
        token = secrets.token_urlsafe(24)
    allowed = None
    if is_loopback(host):
        allowed = {"127.0.0.1", "localhost", "::1", host}
    server = None
    guarded, _ = create_app(console, token=token, allowed_hosts=allowed, stopping=lambda: server.should_exit)
    config = uvicorn.Config(guarded, host=host, port=int(port), log_level="warning", access_log=False,
                            lifespan="off")
    server = uvicorn.Server(config)

    async def main():
        task = asyncio.ensure_future(server.serve())
        while not server.started:
            if task.done():
                return await task
            await asyncio.sleep(0.05)
        sock = server.servers[0].sockets[0].getsockname() if server.servers else (host, port)
        shown = host if ":" not in host else "[{}]".format(host)
        if host in ("0.0.0.0", "::"):
            shown = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
        url = "http://{}:{}/".format(shown, sock[1])
        if token:
            url += "?token=" + token
        if on_ready:
            on_ready(url, token)
        await task

    try:
        asyncio.run(main())
    finally:
        console.close()
